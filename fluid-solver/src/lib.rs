//! Two-phase finite-volume numerical wave tank with a floating, deforming ice sheet
//! (paper sections 2.1–2.3).
