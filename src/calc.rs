//! Analytic feeder loads (seed section 8) and the site back-calculation (section 9.4).
