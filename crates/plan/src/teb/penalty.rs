//! The smooth-ish penalty functions of TEB (`penalties.h`, reference slam-ray-teb.md §4.5).

/// Penalty for leaving `[a + ε, b − ε]`.
pub(crate) fn bound_to_interval(v: f64, a: f64, b: f64, eps: f64) -> f64 {
    if v < a + eps {
        a + eps - v
    } else if v <= b - eps {
        0.0
    } else {
        v - (b - eps)
    }
}

/// Penalty for leaving `[-a + ε, a − ε]`.
pub(crate) fn bound_symmetric(v: f64, a: f64, eps: f64) -> f64 {
    bound_to_interval(v, -a, a, eps)
}

/// Penalty for falling below `a + ε`.
pub(crate) fn bound_from_below(v: f64, a: f64, eps: f64) -> f64 {
    if v >= a + eps { 0.0 } else { a + eps - v }
}

/// TEB's `fast_sigmoid(x) = x / (1 + |x|)`: a smooth sign for the direction of motion.
pub(crate) fn fast_sigmoid(x: f64) -> f64 {
    x / (1.0 + x.abs())
}
