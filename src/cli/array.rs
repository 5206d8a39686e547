//! `fitcoupling array`: the honeycomb nozzle array of Fig. 7 (paper §4.1),
//! composed from one nozzle's fitted fields; its refitted coefficients, its
//! δ and ε over the outer inclination and the optimum.

use std::fmt::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use super::args::parse_list;
use fitcoupling::io::json::{read_coefficients, write_json};
use fitcoupling::io::table_file::write_table;
use fitcoupling::plot::{Chart, Figure, Mark, color, write_figure, xy};
use fitcoupling::stability::array::{
    Array, ArrayGeometry, FIG7_INCLINATION_RAD, FIG7_N_OUTER, FIG7_RADIUS_M, LocalSlopes, NozzleFields, RefitGrid,
    coefficient_file,
};
use fitcoupling::stability::array_scan::{ArrayOptions, ArrayStudy, CraftCriteria, ScanPoint, SpinHeld, study};
use fitcoupling::table::{ColumnData, Table};
use fitcoupling::units;

/// Honeycomb array (Fig. 7): one central and N outer nozzles composed from
/// the file's one-nozzle Eq. 18 fields (each nozzle at its own local offset
/// and inclination, its impulse and angular impulse plus the lever arm);
/// the array's b's and widths refitted from the composed field, δ and ε of
/// the array craft (Eqs. 8, 15) over the outer inclination, the optimum,
/// Fig. 7's claim checked, and the spin-held lateral motion (§4.4).
///
/// Reads craft, laser and the four plane fields (c_m_s, c_L_s, c_m_k,
/// c_L_k); axial.c_m_z where the file has it (else the hover value m·g/P).
/// The array craft is N + 1 copies of the file's craft, the laser adapted to
/// hover it. Assumptions and the JSON format: docs/design.md.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Coefficient file of one nozzle (fitcoupling-coefficients/1).
    pub coeffs: PathBuf,
    /// Number of outer nozzles N (0, or at least 2).
    #[arg(long, default_value_t = FIG7_N_OUTER)]
    pub n_outer: usize,
    /// Outer offset: the ring radius, m.
    #[arg(long, default_value_t = FIG7_RADIUS_M)]
    pub radius_m: f64,
    /// Outer inclination of the design point, rad (> 0 leans towards the
    /// craft axis; default Fig. 7's 10°).
    #[arg(long, default_value_t = FIG7_INCLINATION_RAD, allow_hyphen_values = true, conflicts_with = "inclination_deg")]
    pub inclination_rad: f64,
    /// The same in degrees, the unit of Fig. 7.
    #[arg(long, allow_hyphen_values = true)]
    pub inclination_deg: Option<f64>,
    /// Fraction of the pulse energy that goes to the outer ring, split
    /// equally (default N/(N+1): every nozzle the same).
    #[arg(long)]
    pub outer_energy_share: Option<f64>,
    /// Azimuth of the first outer nozzle from the plane of inclination, rad.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub phase_rad: f64,
    /// Outer inclinations of the scan, rad: A:B:N or comma-separated.
    #[arg(long, default_value = "-0.35:0.35:29", allow_hyphen_values = true)]
    pub scan_rad: String,
    /// Refit grid half-width in θ, rad.
    #[arg(long, default_value_t = RefitGrid::default().theta_rad)]
    pub grid_theta_rad: f64,
    /// Refit grid half-width in r_s and r_k, m.
    #[arg(long, default_value_t = RefitGrid::default().r_m)]
    pub grid_r_m: f64,
    /// Refit grid points per axis.
    #[arg(long, default_value_t = RefitGrid::default().n)]
    pub grid_n: usize,
    /// Array craft mass, kg (default (N+1)·m of the file).
    #[arg(long)]
    pub mass_kg: Option<f64>,
    /// Array craft transverse inertia, kg·m² (default (N+1)·J + N·m·r²/2).
    #[arg(long)]
    pub inertia_kg_m2: Option<f64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Figure of δ and ε vs the outer inclination (SVG, or PNG for .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// The scan as a table (CSV or Parquet by extension).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The array's coefficient file at the design point (refitted fields,
    /// array craft and laser), to fly with `fitcoupling simulate`.
    #[arg(long)]
    pub coeffs_out: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let file = read_coefficients(&a.coeffs)?;
    let inclination_rad = a.inclination_deg.map_or(a.inclination_rad, |d| d * units::RAD_PER_DEG);
    let geometry = ArrayGeometry {
        n_outer: a.n_outer,
        radius_m: a.radius_m,
        inclination_rad,
        outer_energy_share: a.outer_energy_share.unwrap_or(ArrayGeometry::fig7(a.n_outer).outer_energy_share),
        phase_rad: a.phase_rad,
    };
    let opts = ArrayOptions {
        geometry,
        grid: RefitGrid { theta_rad: a.grid_theta_rad, r_m: a.grid_r_m, n: a.grid_n },
        mass_kg: a.mass_kg,
        inertia_kg_m2: a.inertia_kg_m2,
        scan_rad: parse_list("scan-rad", &a.scan_rad)?,
    };
    let s = study(&file, &opts).with_context(|| a.coeffs.display().to_string())?;
    if let Some(path) = &a.coeffs_out {
        let array = Array::new(NozzleFields::from_file(&file)?, geometry)?;
        write_json(path, &coefficient_file(&array, &s.array.refit, Some(s.array_xy.xy_section()), &s.array.craft))?;
    }
    if let Some(path) = &a.out {
        write_table(path, &table(&s.scan)?)?;
    }
    if let Some(path) = &a.plot {
        write_figure(path, &figure(&s))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        print!("{}", render(&s));
    }
    Ok(ExitCode::SUCCESS)
}

fn table(p: &[ScanPoint]) -> anyhow::Result<Table> {
    let mut t = Table::new();
    let mut f = |name: &str, g: &dyn Fn(&ScanPoint) -> f64| {
        t.push(name, ColumnData::F64(p.iter().map(g).collect())).map(|_| ())
    };
    f("inclination_rad", &|x| x.inclination_rad)?;
    f("c_m_s_b_theta", &|x| x.slopes.b_theta_m)?;
    f("c_m_s_b_s", &|x| x.slopes.b_s_m)?;
    f("c_L_s_b_theta", &|x| x.slopes.b_theta_l)?;
    f("c_L_s_b_s", &|x| x.slopes.b_s_l)?;
    f("c_m_k_b_k", &|x| x.b_k_m)?;
    f("delta", &|x| x.delta)?;
    f("epsilon", &|x| x.epsilon)?;
    f("kappa_per_s", &|x| x.kappa_per_s)?;
    f("delta_local", &|x| x.delta_local)?;
    f("epsilon_local", &|x| x.epsilon_local)?;
    f("rel_rms_residual", &|x| x.rel_rms_residual)?;
    t.push("verdict", ColumnData::Str(p.iter().map(|x| x.verdict.to_string()).collect()))?;
    t.push("verdict_local", ColumnData::Str(p.iter().map(|x| x.verdict_local.to_string()).collect()))?;
    Ok(t)
}

fn figure(s: &ArrayStudy) -> Figure {
    let x: Vec<f64> = s.scan.iter().map(|p| p.inclination_rad.to_degrees()).collect();
    let col = |g: fn(&ScanPoint) -> f64| s.scan.iter().map(g).collect::<Vec<f64>>();
    let line = |name: &str, y: Vec<f64>, c: usize, dashed: bool| Mark::Line {
        name: name.into(),
        pts: xy(&x, &y),
        color: color(c),
        dashed,
        dots: !dashed,
        legend: true,
    };
    let design = s.array.geometry.inclination_rad.to_degrees();
    let chart = |title: &str, unit: &str, refit: Vec<f64>, local: Vec<f64>, at: f64| {
        Chart::new(title, "outer inclination θ_o / deg", unit)
            .sized(640.0, 460.0)
            .mark(line("refit (Eq. 18)", refit, 0, false))
            .mark(line("local slopes", local, 1, true))
            .mark(Mark::dots("design point", vec![(design, at)], color(3)))
            .mark(Mark::hline(0.0, "0"))
    };
    let n = s.array.geometry.n_outer;
    Figure::grid(
        vec![
            chart(
                &format!("δ of the array craft (1 + {n} nozzles), beam-riding needs δ > 0"),
                "δ / (J⁻² s⁻²)",
                col(|p| p.delta),
                col(|p| p.delta_local),
                s.array.criteria.delta,
            ),
            chart(
                &format!("ε of the array craft (1 + {n} nozzles), beam-riding needs ε < 0"),
                "ε / (J⁻¹ s⁻¹)",
                col(|p| p.epsilon),
                col(|p| p.epsilon_local),
                s.array.criteria.epsilon,
            ),
        ],
        2,
    )
}

/// One slope row: SI and the paper's unit.
fn slope_row(o: &mut String, name: &str, single: f64, array: f64, paper: (fn(f64) -> f64, &str)) {
    let (conv, unit) = paper;
    let _ = writeln!(
        o,
        "  {name:<16} {single:>12.4e} {array:>12.4e}   ({:>8.3} → {:>8.3} {unit})",
        conv(single),
        conv(array)
    );
}

fn criteria(o: &mut String, name: &str, c: &CraftCriteria) {
    let t = c.period_s.map_or("—".to_string(), |t| format!("{t:.3} s"));
    let _ = writeln!(
        o,
        "  {name:<22} δ = {:>11.4e} J⁻²s⁻², ε = {:>11.4e} J⁻¹s⁻¹, κ = {:.3} s⁻¹, T = {t}: {}",
        c.delta, c.epsilon, c.kappa_per_s, c.verdict
    );
}

fn spin_row(o: &mut String, name: &str, s: &SpinHeld) {
    let w = |x: Option<f64>| x.map_or("none".to_string(), |w| format!("{w:.3} rad/s"));
    let _ = writeln!(
        o,
        "  {name:<8} b_s^(m,s) {:.4e}, b_k^(m,k) {:.4e} N·s/(J·m): {} (ω_s {}, ω_k {})",
        s.b_s_m,
        s.b_k_m,
        if s.restoring { "restoring" } else { "not restoring" },
        w(s.omega_s_rad_per_s),
        w(s.omega_k_rad_per_s)
    );
    let _ = writeln!(
        o,
        "  {:<8} angular b_θ^(L,s) {:.4e} N·m·s/(J·rad), b_s^(L,s) {:.4e}, b_k^(L,k) {:.4e} N·m·s/(J·m)",
        "", s.b_theta_l, s.b_s_l, s.b_k_l
    );
}

/// The study as text, in SI and the paper's units.
pub fn render(s: &ArrayStudy) -> String {
    let mut o = String::new();
    let g = &s.array.geometry;
    let c = &s.array.craft;
    let _ = writeln!(
        o,
        "Honeycomb array (Fig. 7): 1 central + {} outer nozzles at r = {} m, θ_o = {:.4} rad ({:.2}°), \
         outer energy share {:.4}, phase {} rad",
        g.n_outer,
        g.radius_m,
        g.inclination_rad,
        g.inclination_rad.to_degrees(),
        g.outer_energy_share,
        g.phase_rad
    );
    let _ = writeln!(
        o,
        "Array craft: m = {:.4} kg, J = {:.4e} kg·m², E_L = {:.1} J at {} Hz (hover: c_m_z = {:.4e} N·s/J; \
         single nozzle's c_m_z {:.4e} from {})",
        c.mass_kg,
        c.inertia_transverse_kg_m2,
        c.pulse_energy_j,
        c.rep_rate_hz,
        s.array.c_m_z,
        s.single.c_m_z,
        s.single.c_m_z_source
    );
    let _ = writeln!(
        o,
        "Refit grid: θ ±{} rad, r ±{} m, {}³ poses; relative RMS residuals c_m_s {:.2e}, c_L_s {:.2e}, \
         c_m_k {:.2e}, c_L_k {:.2e}",
        s.grid.theta_rad,
        s.grid.r_m,
        s.grid.n,
        s.array.refit.c_m_s.rel_rms_residual,
        s.array.refit.c_L_s.rel_rms_residual,
        s.array.refit.c_m_k.rel_rms_residual,
        s.array.refit.c_L_k.rel_rms_residual
    );
    let _ = writeln!(o, "\nSlopes per joule of pulse energy: single nozzle → array (refit)");
    let (one, arr): (&LocalSlopes, LocalSlopes) = (&s.single.slopes, s.array.refit.field_slopes());
    let (deg_m, mm_m) = (
        (units::si_to_n_per_mw_deg as fn(f64) -> f64, "N/(MW·deg)"),
        (units::si_to_n_per_mw_mm as fn(f64) -> f64, "N/(MW·mm)"),
    );
    let (deg_l, mm_l) = (
        (units::si_to_mnm_per_mw_deg as fn(f64) -> f64, "mN·m/(MW·deg)"),
        (units::si_to_mnm_per_mw_mm as fn(f64) -> f64, "mN·m/(MW·mm)"),
    );
    slope_row(&mut o, "c_m_s.b_theta", one.c_m_s.b_theta, arr.c_m_s.b_theta, deg_m);
    slope_row(&mut o, "c_m_s.b_s", one.c_m_s.b_s, arr.c_m_s.b_s, mm_m);
    slope_row(&mut o, "c_L_s.b_theta", one.c_L_s.b_theta, arr.c_L_s.b_theta, deg_l);
    slope_row(&mut o, "c_L_s.b_s", one.c_L_s.b_s, arr.c_L_s.b_s, mm_l);
    slope_row(&mut o, "c_m_k.b_k", one.c_m_k.b_k, arr.c_m_k.b_k, mm_m);
    slope_row(&mut o, "c_L_k.b_k", one.c_L_k.b_k, arr.c_L_k.b_k, mm_l);
    let w = |f: &fitcoupling::stability::array::RefitField| {
        let v = |n: &str| f.params.get(n).copied().flatten().map_or("null".to_string(), |x| format!("{x:.4e}"));
        format!("σ_θ {} rad, σ_s {} m, σ_k {} m", v("sigma_theta"), v("sigma_s"), v("sigma_k"))
    };
    let _ = writeln!(o, "  widths: c_m_s {}; c_L_s {}", w(&s.array.refit.c_m_s), w(&s.array.refit.c_L_s));
    let xy = &s.array_xy;
    let b = |f: &fitcoupling::stability::array::RefitField, n: &str| f.params.get(n).copied().flatten().unwrap_or(0.0);
    let _ = writeln!(
        o,
        "  x/y model (Eq. 21): c_m_x b_θx {:.4e}, b_x {:.4e}; c_m_y b_θy {:.4e}, b_y {:.4e}; \
         c_L_x b_θx {:.4e}, b_x {:.4e}; c_L_y b_θy {:.4e}, b_y {:.4e} (relative RMS residuals ≤ {:.2e})",
        b(&xy.c_m_x, "b_theta_x"),
        b(&xy.c_m_x, "b_x"),
        b(&xy.c_m_y, "b_theta_y"),
        b(&xy.c_m_y, "b_y"),
        b(&xy.c_L_x, "b_theta_x"),
        b(&xy.c_L_x, "b_x"),
        b(&xy.c_L_y, "b_theta_y"),
        b(&xy.c_L_y, "b_y"),
        [&xy.c_m_x, &xy.c_L_x, &xy.c_m_y, &xy.c_L_y].iter().map(|f| f.rel_rms_residual).fold(0.0, f64::max)
    );
    let _ = writeln!(o, "\nBeam-riding criteria (Eqs. 8, 15)");
    criteria(&mut o, "single nozzle", &s.single.criteria);
    criteria(&mut o, "array (refit)", &s.array.criteria);
    criteria(&mut o, "array (local slopes)", &s.array.criteria_local);
    let cl = &s.claim;
    let _ = writeln!(o, "\nFig. 7's claim, \"enhanced restoring lateral impulse components\"");
    let _ = writeln!(
        o,
        "  one outer nozzle at the aligned craft: c_m_s = {:.4e} N·s/J ({:.4e} from θ_o, {:.4e} from r), \
         towards the axis when < 0; the ring's net {:.1e}",
        cl.outer_c_m_s, cl.outer_c_m_s_from_inclination, cl.outer_c_m_s_from_offset, cl.ring_c_m_s
    );
    let _ = writeln!(
        o,
        "  restoring slope b_s^(m,s): {:.4e} → {:.4e} N·s/(J·m) ({:.3}×): {}",
        cl.b_s_m_single,
        cl.b_s_m_array,
        cl.b_s_m_array / cl.b_s_m_single,
        if cl.restoring_enhanced { "enhanced" } else { "not enhanced" }
    );
    let _ = writeln!(
        o,
        "  the same ring uninclined (θ_o = 0): b_s^(m,s) = {:.4e} N·s/(J·m); the inclination: {}",
        cl.b_s_m_uninclined,
        if cl.restoring_enhanced_by_inclination { "enhances it" } else { "does not enhance it" }
    );
    let _ = writeln!(o, "  b_θ^(m,s): {:.4e} → {:.4e} N·s/(J·rad)", cl.b_theta_m_single, cl.b_theta_m_array);
    let _ = writeln!(o, "\nSpin-held craft (§4.4: the angular motion held, lateral only)");
    spin_row(&mut o, "single", &s.spin.single);
    spin_row(&mut o, "array", &s.spin.array);
    let _ = writeln!(o, "\nScan over the outer inclination (refit; local-slope δ, ε beside)");
    let _ = writeln!(
        o,
        "  {:>8} {:>7} {:>12} {:>12} {:>12} {:>12} {:>9}  {:<21} local",
        "θ_o/rad", "θ_o/°", "δ", "ε", "δ local", "ε local", "κ/s⁻¹", "verdict"
    );
    for p in &s.scan {
        let _ = writeln!(
            o,
            "  {:>8.4} {:>7.2} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>9.4}  {:<21} {}",
            p.inclination_rad,
            p.inclination_rad.to_degrees(),
            p.delta,
            p.epsilon,
            p.delta_local,
            p.epsilon_local,
            p.kappa_per_s,
            p.verdict.to_string(),
            p.verdict_local
        );
    }
    if let Some(opt) = &s.optimum {
        let runs = if opt.beam_riding_rad.is_empty() {
            "none".to_string()
        } else {
            opt.beam_riding_rad
                .iter()
                .map(|[a, b]| format!("[{a:.4}, {b:.4}] rad ([{:.2}°, {:.2}°])", a.to_degrees(), b.to_degrees()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(o, "  beam-riding inclinations in the scan: {runs}");
        let margin = opt.margin.map_or(String::new(), |m| format!(", margin min(√δ, −ε) = {m:.4e} J⁻¹s⁻¹"));
        let _ = writeln!(
            o,
            "  optimum ({}): θ_o = {:.4} rad ({:.2}°), δ = {:.4e}, ε = {:.4e}, κ = {:.4} s⁻¹, {}{margin}",
            opt.criterion,
            opt.inclination_rad,
            opt.inclination_rad.to_degrees(),
            opt.delta,
            opt.epsilon,
            opt.kappa_per_s,
            opt.verdict
        );
    }
    o
}
