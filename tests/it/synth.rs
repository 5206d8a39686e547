//! `fitcoupling synth` end to end: the written pixels are the DLT projections
//! of the true marker positions (exactly without noise, to 0.3 px with it),
//! occlusion, determinism by seed, the consistency of truth.json with the
//! truth coefficients, and the paper's observation that hover flights of the
//! hover_a craft leave the beam from near-perfect alignment.

use std::collections::BTreeMap;
use std::path::Path;

use assert_cmd::Command;
use nalgebra::Vector3;

use fitcoupling::camera::Dlt;
use fitcoupling::io::json::read_coefficients;
use fitcoupling::io::table_file::read_table;
use fitcoupling::sim::synth::{BodyPose, Pinhole, SceneParams, Shell, SynthTruth, hover_markers, visible_markers};

fn bin() -> Command {
    Command::cargo_bin("fitcoupling").unwrap()
}

fn fixture(name: &str) -> String {
    format!("{}/fixtures/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Run `synth` on the hover truth with a short flight and extra flags.
fn synth(dir: &Path, extra: &[&str]) {
    let out = bin()
        .args(["synth", &fixture("truth_hover.json"), "--flights", "3", "--duration-s", "0.4", "--quiet", "--out-dir"])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

fn read_dlt(path: &Path) -> Vec<Dlt> {
    let text = std::fs::read_to_string(path).unwrap();
    let rows: Vec<Vec<f64>> =
        text.lines().map(|l| l.split(',').map(|x| x.trim().parse::<f64>().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 11, "dlt.csv has 11 rows");
    let n = rows[0].len();
    (0..n)
        .map(|j| {
            let mut l = [0.0; 11];
            for (i, r) in rows.iter().enumerate() {
                l[i] = r[j];
            }
            Dlt(l)
        })
        .collect()
}

fn read_truth(path: &Path) -> SynthTruth {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// For every written observation: (written − reprojected) pixels.
fn reprojection_residuals(dir: &Path) -> Vec<[f64; 2]> {
    let dlts = read_dlt(&dir.join("dlt.csv"));
    let truth = read_truth(&dir.join("truth.json"));
    let tracks = read_table(&dir.join("tracks.csv")).unwrap();
    let markers: BTreeMap<String, Vector3<f64>> =
        truth.craft.markers_m.iter().map(|(k, v)| (k.clone(), Vector3::from(*v))).collect();
    let com = Vector3::from(truth.craft.com_m);
    let offsets = &truth.config.scene.time_offsets_s;
    let flight = tracks.i64("flight").unwrap();
    let t = tracks.f64("t_s").unwrap();
    let cam = tracks.i64("camera").unwrap();
    let name = tracks.str("marker").unwrap();
    let u = tracks.f64("u_px").unwrap();
    let v = tracks.f64("v_px").unwrap();
    let mut paths = BTreeMap::new();
    let mut out = Vec::with_capacity(u.len());
    for i in 0..u.len() {
        let f = flight[i] as u32;
        let path = paths.entry(f).or_insert_with(|| truth.flight_path(f).unwrap());
        let j = cam[i] as usize;
        let pose = path.state_at(t[i] + offsets[j - 1]).pose();
        let p = pose.to_lab(&com, &markers[&name[i]]);
        let (pu, pv) = dlts[j - 1].project(&p);
        out.push([u[i] - pu, v[i] - pv]);
    }
    out
}

#[test]
fn zero_noise_pixels_are_the_dlt_projections() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &["--pixel-noise-px", "0", "--drop-prob", "0"]);
    let res = reprojection_residuals(dir.path());
    assert!(res.len() > 1000);
    // Pixels are written rounded to 1e-4 px; nothing else differs.
    let worst = res.iter().flat_map(|r| r.iter()).fold(0.0_f64, |a, b| a.max(b.abs()));
    assert!(worst <= 0.5e-4 + 1e-9, "worst residual {worst} px");
}

#[test]
fn noisy_pixels_scatter_by_the_pixel_noise() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &[]);
    let res = reprojection_residuals(dir.path());
    let n = (2 * res.len()) as f64;
    let mean = res.iter().flat_map(|r| r.iter()).sum::<f64>() / n;
    let rms = (res.iter().flat_map(|r| r.iter()).map(|x| x * x).sum::<f64>() / n).sqrt();
    // 0.3 px Gaussian: the rms of ~10⁴ draws is within 2% of 0.3.
    assert!((rms - 0.3).abs() < 0.006, "rms {rms}");
    assert!(mean.abs() < 0.01, "mean {mean}");
}

#[test]
fn dropped_frames_and_camera_offset_are_as_configured() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &["--drop-prob", "0.2", "--pixel-noise-px", "0"]);
    let tracks = read_table(&dir.path().join("tracks.csv")).unwrap();
    let truth = read_truth(&dir.path().join("truth.json"));
    let flight = tracks.i64("flight").unwrap();
    let frame = tracks.i64("frame").unwrap();
    let cam = tracks.i64("camera").unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for i in 0..flight.len() {
        seen.insert((flight[i], frame[i], cam[i]));
    }
    let total: usize = truth.flights.iter().map(|f| 2 * f.n_frames).sum();
    let kept = seen.len() as f64 / total as f64;
    // 20% drops: the kept fraction of ~1300 camera frames is 0.8 ± 0.033 (3σ).
    assert!((kept - 0.8).abs() < 0.033, "kept {kept}");
    // The residuals stay exact: camera 2 is rendered at t + 0.2 ms, which the
    // reprojection accounts for; without the offset it would not be exact.
    let res = reprojection_residuals(dir.path());
    assert!(res.iter().flat_map(|r| r.iter()).all(|x| x.abs() <= 0.5e-4 + 1e-9));
    assert_eq!(truth.config.scene.time_offsets_s, vec![0.0, 2.0e-4]);
}

#[test]
fn occlusion_of_a_simple_geometry() {
    // A camera on +x looking at the origin; markers at ±x with outward normals ±x.
    let cam = Pinhole::look_at(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros(), 1000.0, [1000, 1000]).unwrap();
    let p = Vector3::new(0.05, 0.0, 0.0);
    assert!(cam.faces(&p, &Vector3::x(), 0.0));
    assert!(!cam.faces(&-p, &-Vector3::x(), 0.0));
    // A normal at 80° from the line of sight is seen with cos_min 0 but not with cos_min 0.2.
    let n80 = Vector3::new(80f64.to_radians().cos(), 80f64.to_radians().sin(), 0.0);
    assert!(cam.faces(&Vector3::zeros(), &n80, 0.0));
    assert!(!cam.faces(&Vector3::zeros(), &n80, 0.2));

    // The untilted hover craft, cameras level with it: side A faces both
    // cameras (azimuths ∓45°, the markers at ±15° and ±40°), side B (the same
    // + 180°) faces away; turned by 180° about its axis it is the reverse.
    let markers = hover_markers(&Shell::default());
    let com = Vector3::new(0.0, 0.0, 0.025);
    let seen_by = |scene: &SceneParams, roll: f64| -> Vec<Vec<String>> {
        let pose = BodyPose {
            com_m: Vector3::new(0.0, 0.0, 0.06),
            orientation: nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll),
        };
        scene
            .cameras()
            .unwrap()
            .iter()
            .map(|cam| {
                visible_markers(cam, &markers, &com, &pose, scene.visibility_cos_min)
                    .iter()
                    .map(|(i, _)| markers[*i].name.clone())
                    .collect()
            })
            .collect()
    };
    let level = SceneParams { camera_elevation_rad: 0.0, ..Default::default() };
    let a = vec!["A1", "A2", "A3", "A4"];
    let b = vec!["B1", "B2", "B3", "B4"];
    assert_eq!(seen_by(&level, 0.0), vec![a.clone(), a.clone()]);
    assert_eq!(seen_by(&level, std::f64::consts::PI), vec![b.clone(), b.clone()]);
    // From 15° above the shell's upward-tilted normals show more: side A is
    // still seen by both cameras, B2 and B3 (≥ 110° from either camera in
    // azimuth) stay hidden; B1 and B4 (95° away) are near grazing.
    let scene = SceneParams::default();
    for seen in seen_by(&scene, 0.0) {
        assert!(a.iter().all(|m| seen.iter().any(|s| s == m)), "{seen:?}");
        assert!(!seen.iter().any(|s| s == "B2" || s == "B3"), "{seen:?}");
    }
    // Rolled by 60° about its axis (level cameras): the markers move by +60°
    // in azimuth, A1..A4 to 20°, 45°, 75°, 100° and B1..B4 to 200°, 215°,
    // 255°, 280°. Camera 1 (−45°) then sees A1 (65° away), B3 (60°) and B4
    // (35°) but not A3 (120°), A4 (145°), B1 (115°) or B2 (100°); camera 2
    // (+45°) sees A1..A4 (≤ 55°) and none of side B (≥ 125°).
    let seen = seen_by(&level, 60f64.to_radians());
    let has = |j: usize, m: &str| seen[j].iter().any(|s| s == m);
    for m in ["A1", "B3", "B4"] {
        assert!(has(0, m), "camera 1 should see {m}: {:?}", seen[0]);
    }
    for m in ["A3", "A4", "B1", "B2"] {
        assert!(!has(0, m), "camera 1 should not see {m}: {:?}", seen[0]);
    }
    assert_eq!(seen[1], a);
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    ["tracks.csv", "dlt.csv", "laser.csv", "craft.json", "truth.json"]
        .iter()
        .map(|n| (n.to_string(), std::fs::read(dir.join(n)).unwrap()))
        .collect()
}

#[test]
fn same_seed_same_files_other_seed_other_files() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    synth(a.path(), &["--seed", "7"]);
    synth(b.path(), &["--seed", "7"]);
    synth(c.path(), &["--seed", "8"]);
    let (fa, fb, fc) = (files(a.path()), files(b.path()), files(c.path()));
    assert_eq!(fa, fb);
    for name in ["tracks.csv", "laser.csv", "truth.json"] {
        assert_ne!(fa[name], fc[name], "{name}");
    }
    // The cameras and the craft do not depend on the seed.
    assert_eq!(fa["dlt.csv"], fc["dlt.csv"]);
    assert_eq!(fa["craft.json"], fc["craft.json"]);
}

#[test]
fn truth_pulses_follow_the_truth_coefficients() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), &[]);
    let truth = read_truth(&dir.path().join("truth.json"));
    let coeffs = read_coefficients(Path::new(&fixture("truth_hover.json"))).unwrap();
    let model = coeffs.coupling_model();
    let plane = model.plane.unwrap();
    let axial = model.axial.unwrap();
    let laser = read_table(&dir.path().join("laser.csv")).unwrap();
    assert_eq!(laser.names(), ["flight", "t_s", "energy_J"]);
    let mut n = 0;
    for f in &truth.flights {
        for p in &f.pulses {
            let (th, rs, rk) = (p.geometry.theta_rad, p.geometry.r_s_m, p.geometry.r_k_m);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-9);
            assert!(close(p.coefficients.c_m_s, plane.c_m_s.eval(th, rs, rk)));
            assert!(close(p.coefficients.c_L_s, plane.c_L_s.eval(th, rs, rk)));
            assert!(close(p.coefficients.c_m_k, plane.c_m_k.eval(th, rs, rk)));
            assert!(close(p.coefficients.c_L_k, plane.c_L_k.eval(th, rs, rk)));
            assert!(close(p.coefficients.c_m_z, axial.eval(th, (rs * rs + rk * rk).sqrt())));
            // Δp = E·(c_m_s·s + c_m_k·k + c_m_z·ẑ), ΔL = E·(c_L_k·s − c_L_s·k).
            let (s, k) = fitcoupling::geometry::plane_basis(p.geometry.phi_rad);
            let dp = p.energy_j
                * (p.coefficients.c_m_s * s + p.coefficients.c_m_k * k + p.coefficients.c_m_z * Vector3::z());
            let dl = p.energy_j * (p.coefficients.c_L_k * s - p.coefficients.c_L_s * k);
            // c_L_x = −ΔL_y/E, c_L_y = ΔL_x/E.
            assert!(
                (p.coefficients.c_L_x + p.dl_n_m_s[1] / p.energy_j).abs()
                    <= 1e-12 * p.coefficients.c_L_x.abs().max(1e-12)
            );
            assert!(
                (p.coefficients.c_L_y - p.dl_n_m_s[0] / p.energy_j).abs()
                    <= 1e-12 * p.coefficients.c_L_y.abs().max(1e-12)
            );
            assert!((dp - Vector3::from(p.dp_n_s)).norm() <= 1e-12 * dp.norm());
            assert!((dl - Vector3::from(p.dl_n_m_s)).norm() <= 1e-12 * dl.norm().max(1e-12));
            n += 1;
        }
    }
    assert_eq!(n, laser.n_rows());
    // Each flight starts hovering at 6 cm: the centre of mass at the pulses.
    for f in &truth.flights {
        assert!((f.pulses[0].position_m[2] - 0.06).abs() < 1e-12);
    }
}

#[test]
fn bad_truth_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"format": "fitcoupling-coefficients/1", "plane": {}}"#).unwrap();
    let out = bin().args(["synth"]).arg(&bad).arg("--out-dir").arg(dir.path()).output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("bad.json") && e.contains("$.craft"), "{e}");
    let out = bin()
        .args(["synth", &fixture("truth_hover.json"), "--pixel-noise-px=-1", "--out-dir"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    // The flag that was given, not the scene key under the truth file's name.
    assert!(e.contains("--pixel-noise-px") && !e.contains("truth_hover.json"), "{e}");
}

/// Parity with the paper (§3.A.1): "the lightcraft failed to exhibit a
/// quasi-stable state of dynamic equilibrium in a hovering flight for longer
/// than 8 pulses, i.e. 0.32 seconds". From near-perfect alignment the
/// simulated hover flights of the hover_a craft (the fixture's truth and
/// flight settings, without jitter, a 10 s limit) must leave the beam. The
/// table it prints (`cargo test --test it synth::parity -- --nocapture`) is the
/// one in docs/synthetic.md: flight duration to drop-off, and the number of
/// pulses before the offset first exceeds 1 mm or the inclination 1°.
#[test]
fn parity_near_perfect_alignment_leaves_the_beam() {
    use fitcoupling::sim::pulsed::FixedBeam;
    use fitcoupling::sim::synth::{FlightParams, hover_launch, hover_simulator};
    let truth = read_coefficients(Path::new(&fixture("truth_hover.json"))).unwrap();
    let params = FlightParams { duration_s: 10.0, energy_jitter_rel: 0.0, ..Default::default() };
    let sim = hover_simulator(&truth, &params).unwrap();
    println!(
        "| launch offset r0 | launch tilt θ0 | duration (s) | pulses | drop-off | quasi-stable pulses (r < 1 mm, θ < 1°) |"
    );
    println!("|---|---|---|---|---|---|");
    let mut durations = Vec::new();
    for (r0, th0) in
        [(1e-3, 0.0), (1e-4, 0.0), (1e-5, 0.0), (0.0, 1e-2), (0.0, 1e-3), (0.0, 1e-4), (0.0, 1e-5), (1e-5, 1e-5)]
    {
        let launch = hover_launch(&sim, &truth, 0.06, [r0, 0.0], [th0, 0.0]);
        let f = sim.simulate(&launch, &mut FixedBeam([0.0, 0.0]), None).unwrap();
        let quasi = f
            .pulses
            .iter()
            .position(|p| p.geometry.r_x_m.hypot(p.geometry.r_y_m) > 1e-3 || p.geometry.theta_rad > 1f64.to_radians())
            .unwrap_or(f.pulses.len());
        println!(
            "| {:.0e} m | {:.0e} rad | {:.2} | {} | {} | {} |",
            r0, th0, f.summary.duration_s, f.summary.n_pulses, f.summary.reason, quasi
        );
        // Every flight drops off before the limit: no beam riding.
        assert_ne!(f.summary.reason.as_str(), "duration", "r0 {r0}, θ0 {th0}");
        durations.push((r0, th0, f.summary.duration_s));
    }
    // Ten times better alignment buys a constant extra time: the amplitude
    // grows as exp(κt) with the κ of the linear analysis (Table 1: 0.97 s⁻¹),
    // so each decade adds ln(10)/κ ≈ 2.4 s. Below 0.1 mm and 1 mrad (the
    // linear regime; larger launches meet the Lorentz damping early) the
    // pulsed flights agree within 5%.
    let kappa = 0.968;
    for w in durations.windows(2) {
        let linear = w[0].0 <= 1e-4 && w[0].1 <= 1e-3;
        if linear && (w[0].0 == 0.0) == (w[1].0 == 0.0) && w[1].0 + w[1].1 > 0.0 {
            let gain = w[1].2 - w[0].2;
            let want = 10f64.ln() / kappa;
            assert!((gain - want).abs() < 0.05 * want, "{w:?}: {gain} s per decade, want {want}");
        }
    }
}

/// The shipped fixtures are what `just fixtures` writes (same commands, byte
/// for byte), so a change in the simulator or renderer shows up here and the
/// fixtures are regenerated deliberately.
#[test]
fn shipped_fixtures_are_reproducible() {
    let justfile = std::fs::read_to_string(format!("{}/justfile", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let recipe: Vec<&str> = justfile
        .lines()
        .skip_while(|l| !l.starts_with("fixtures:"))
        .skip(1)
        .take_while(|l| l.starts_with("    "))
        .collect();
    assert_eq!(recipe.len(), 2, "{recipe:?}");
    let dir = tempfile::tempdir().unwrap();
    for line in recipe {
        let args: Vec<&str> = line.split_whitespace().skip_while(|a| *a != "synth").collect();
        let out_at = args.iter().position(|a| *a == "--out-dir").unwrap();
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join(args[out_at + 1]);
        let fresh = dir.path().join(args[out_at + 1].replace('/', "_"));
        let mut cmd = bin();
        cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
        cmd.args(&args[..out_at]).arg("--quiet").arg("--out-dir").arg(&fresh);
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let (a, b) = (files(&shipped), files(&fresh));
        for name in a.keys() {
            assert!(a[name] == b[name], "{}/{name} differs from a fresh `just fixtures`", shipped.display());
        }
    }
}

/// The two truths are what their fixtures stand for: Eq. 19/20 (Table 1:
/// δ = −1.27e-4 J⁻²s⁻², unstable-oscillatory) with c0·P = m·g, and a
/// theoretical configuration with δ > 0 and ε < 0 (beam-riding).
#[test]
fn truth_files_have_the_intended_verdicts() {
    use fitcoupling::stability::{Analysis, Drive, PlaneSlopes};
    for (name, verdict, lift) in
        [("truth_hover.json", "unstable-oscillatory", 1.0), ("truth_beam_riding.json", "beam-riding", 1.005)]
    {
        let c = read_coefficients(Path::new(&fixture(name))).unwrap();
        let craft = c.craft.as_ref().unwrap();
        let laser = c.laser.as_ref().unwrap();
        let p = c.plane.as_ref().unwrap();
        let (ms, ls) = (p.c_m_s.as_ref().unwrap(), p.c_L_s.as_ref().unwrap());
        let slopes = PlaneSlopes {
            b_theta_m: ms.b("b_theta"),
            b_s_m: ms.b("b_s"),
            b_theta_l: ls.b("b_theta"),
            b_s_l: ls.b("b_s"),
        };
        let drive =
            Drive { mass_kg: craft.mass_kg, inertia_kg_m2: craft.inertia_transverse_kg_m2, power_w: laser.power_w() };
        let an = Analysis::new(&slopes, &drive);
        assert_eq!(an.verdict.as_str(), verdict, "{name}");
        let c0 = c.axial.as_ref().unwrap().c_m_z.as_ref().unwrap().b("c0");
        let weight = craft.mass_kg * fitcoupling::units::G0_M_S2;
        assert!((c0 * laser.power_w() / weight - lift).abs() < 1e-12, "{name}: c0·P/(m·g)");
        if name == "truth_hover.json" {
            assert!((an.delta + 1.27e-4).abs() < 0.005e-4, "{}", an.delta);
            assert_eq!(c.plane.as_ref().unwrap().c_L_k.as_ref().unwrap().b("b_k"), 4e-5);
        }
    }
}

/// The sizing estimate behaves as a Fisher-information estimate must: the
/// per-pulse and slope errors scale linearly with the pixel noise (the
/// flights are the same, only the noise differs), and drop as the number of
/// flights grows (the 12 flights contain the first 4).
#[test]
fn precision_estimate_scales_with_noise_and_data() {
    use fitcoupling::sim::synth::{SynthConfig, generate, precision_estimate};
    let truth = read_coefficients(Path::new(&fixture("truth_hover.json"))).unwrap();
    let mut cfg = SynthConfig { flights: 4, ..Default::default() };
    cfg.flight.duration_s = 1.0;
    let est = |cfg: &SynthConfig| {
        let e = generate(&truth, cfg).unwrap();
        precision_estimate(&e.truth, &e.dlts).unwrap()
    };
    let a = est(&cfg);
    cfg.scene.pixel_noise_px = 0.6;
    let b = est(&cfg);
    assert!((b.sigma_c_m_s / a.sigma_c_m_s - 2.0).abs() < 1e-9);
    assert!((b.sigma_c_L_s / a.sigma_c_L_s - 2.0).abs() < 1e-9);
    for i in 0..4 {
        assert!((b.slope_stderr[i] / a.slope_stderr[i] - 2.0).abs() < 1e-9);
    }
    cfg.scene.pixel_noise_px = 0.3;
    cfg.flights = 12;
    let c = est(&cfg);
    assert!(c.n_pulses > 2 * a.n_pulses);
    for i in 0..4 {
        assert!(c.slope_stderr[i] < a.slope_stderr[i], "{i}");
    }
    // Per pulse: a few 1e-6 N·s/J (≈ 1% of c0 = 2.5e-4) and ≈ 5e-8 N·m·s/J.
    assert!(a.sigma_c_m_s > 3e-7 && a.sigma_c_m_s < 5e-6, "{}", a.sigma_c_m_s);
    assert!(a.sigma_c_L_s > 1e-8 && a.sigma_c_L_s < 2e-7, "{}", a.sigma_c_L_s);
}

/// Sizing check through the real ingest (ingest-core's pipeline) and a
/// weighted linear fit of c_m_s and c_L_s with the truth's widths held fixed
/// (the fitter proper is another module): per-pulse errors, slope errors,
/// δ ± σ and P(beam-riding) for the two fixtures' settings. Ignored by
/// default (≈ 30 s in debug); `cargo test --test it synth::sizing -- --ignored --nocapture`
/// prints the numbers quoted in docs/synthetic.md.
#[test]
#[ignore]
fn sizing_through_the_ingest() {
    use fitcoupling::camera::Rig;
    use fitcoupling::coupling::{PlaneField, lorentz};
    use fitcoupling::ingest::tracks::{LaserSource, Tracks};
    use fitcoupling::ingest::{IngestConfig, ingest};
    use fitcoupling::sim::synth::{SynthConfig, generate, precision_estimate};
    use fitcoupling::stability::{Analysis, Drive, PlaneSlopes, uncertainty};
    for (name, seed, flights, off, tilt, verdict) in [
        ("truth_hover.json", 1, 30, 0.002, 0.01, "unstable-oscillatory"),
        ("truth_beam_riding.json", 2, 12, 0.003, 0.015, "beam-riding"),
    ] {
        let truth = read_coefficients(Path::new(&fixture(name))).unwrap();
        let mut cfg = SynthConfig { seed, flights, ..Default::default() };
        cfg.launch.sigma_offset_m = off;
        cfg.launch.sigma_tilt_rad = tilt;
        let e = generate(&truth, &cfg).unwrap();
        let est = precision_estimate(&e.truth, &e.dlts).unwrap();
        let rig = Rig { cameras: e.dlts.clone() };
        let out = ingest(
            &Tracks::Image(e.tracks.clone()),
            Some(&rig),
            &e.truth.craft,
            &LaserSource::Log(e.laser.clone()),
            &IngestConfig::default(),
        )
        .unwrap();
        let (mut dm, mut dl) = (vec![], vec![]);
        for p in &out.pulses {
            let t = &e.truth.flights[(p.flight - 1) as usize].pulses[(p.pulse - 1) as usize];
            assert!((t.t_s - p.t_s.value).abs() < 1e-6);
            dm.push(p.coefficients.c_m_s.value - t.coefficients.c_m_s);
            dl.push(p.coefficients.c_L_s.value - t.coefficients.c_L_s);
        }
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let plane = truth.coupling_model().plane.unwrap();
        let fit = |f: &PlaneField, lat: bool| {
            let mut a = nalgebra::Matrix2::<f64>::zeros();
            let mut b = nalgebra::Vector2::<f64>::zeros();
            for p in &out.pulses {
                let (th, rs, rk) = (p.geometry.theta_rad.value, p.geometry.r_s_m.value, p.geometry.r_k_m.value);
                let d = lorentz(th, f.sigma_theta) * lorentz(rs, f.sigma_s) * lorentz(rk, f.sigma_k);
                let j = nalgebra::Vector2::new(th / d, rs / d);
                let y = if lat { p.coefficients.c_m_s } else { p.coefficients.c_L_s };
                a += j * j.transpose() / (y.err * y.err);
                b += j * y.value / (y.err * y.err);
            }
            let c = a.try_inverse().unwrap();
            (c * b, c)
        };
        let (bm, cm) = fit(&plane.c_m_s, true);
        let (bl, cl) = fit(&plane.c_L_s, false);
        let slopes = PlaneSlopes { b_theta_m: bm[0], b_s_m: bm[1], b_theta_l: bl[0], b_s_l: bl[1] };
        let mut cov = [[0.0; 4]; 4];
        for i in 0..2 {
            for j in 0..2 {
                cov[i][j] = cm[(i, j)];
                cov[2 + i][2 + j] = cl[(i, j)];
            }
        }
        let c = e.truth.coefficients.craft.as_ref().unwrap();
        let drive = Drive { mass_kg: c.mass_kg, inertia_kg_m2: c.inertia_transverse_kg_m2, power_w: 2750.0 };
        let an = Analysis::new(&slopes, &drive);
        let u = uncertainty::propagate(&slopes, cov, &drive, &Default::default());
        println!("{name}: {} of {} pulses ingested", out.pulses.len(), e.laser.len());
        println!(
            "  per pulse: rms error c_m_s {:.3e} (estimate {:.3e}), c_L_s {:.3e} (estimate {:.3e})",
            rms(&dm),
            est.sigma_c_m_s,
            rms(&dl),
            est.sigma_c_L_s
        );
        let truth_b = [plane.c_m_s.b_theta, plane.c_m_s.b_s, plane.c_L_s.b_theta, plane.c_L_s.b_s];
        for (i, label) in ["b_theta c_m_s", "b_s     c_m_s", "b_theta c_L_s", "b_s     c_L_s"].iter().enumerate() {
            let v = slopes.to_array()[i];
            let se = cov[i][i].sqrt();
            println!(
                "  {label}: {v:+.4e} ± {se:.2e} (truth {:+.4e}, {:+.1}σ; estimate σ {:.2e})",
                truth_b[i],
                (v - truth_b[i]) / se,
                est.slope_stderr[i]
            );
        }
        println!(
            "  δ = {:+.3e} ± {:.3e}, ε = {:+.3e} ± {:.3e}, verdict {}, P(beam-riding) = {:.3}",
            an.delta, u.delta.stderr, an.epsilon, u.epsilon.stderr, an.verdict, u.p_beam_riding
        );
        assert_eq!(an.verdict.as_str(), verdict);
        if verdict == "beam-riding" {
            assert!(u.p_beam_riding > 0.9);
        } else {
            assert!(u.p_beam_riding < 0.1);
        }
    }
}

/// A pulse of `truth.json` is the simulator's record read back: every field
/// the file carries survives the round trip bit for bit, the flight number
/// comes from the enclosing flight, and the angular momentum (not in the
/// file) is `None`.
#[test]
fn truth_pulses_round_trip_through_json() {
    use fitcoupling::sim::synth::{SynthConfig, generate};
    let truth = read_coefficients(Path::new(&fixture("truth_hover.json"))).unwrap();
    let mut cfg = SynthConfig { flights: 2, ..Default::default() };
    cfg.flight.duration_s = 0.3;
    let e = generate(&truth, &cfg).unwrap();
    let back: SynthTruth = serde_json::from_str(&serde_json::to_string(&e.truth).unwrap()).unwrap();
    for (f, g) in e.truth.flights.iter().zip(&back.flights) {
        assert!(!f.pulses.is_empty());
        for (p, q) in f.pulses.iter().zip(&g.pulses) {
            assert_eq!(q.flight, f.flight);
            assert!(p.detail.angular_momentum.is_some() && q.detail.angular_momentum.is_none());
            let mut p = *p;
            p.detail.angular_momentum = None;
            assert_eq!(p, *q);
        }
    }
    // The impulse keys are the pulse table's spelling (dp_Ns, dL_Nms); files
    // written before that rename (dp_N_s, dL_N_m_s) read the same.
    let text = serde_json::to_string(&e.truth).unwrap();
    assert!(text.contains("\"dp_Ns\"") && text.contains("\"dL_Nms\"") && !text.contains("dp_N_s"));
    let old: SynthTruth =
        serde_json::from_str(&text.replace("\"dp_Ns\"", "\"dp_N_s\"").replace("\"dL_Nms\"", "\"dL_N_m_s\"")).unwrap();
    assert_eq!(old, back);
}
