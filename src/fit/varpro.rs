//! Variable-projection start values for the Lorentz models.
