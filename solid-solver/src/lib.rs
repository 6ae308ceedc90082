//! St. Venant–Kirchhoff solid solver for the floating ice sheet (paper section 2.4).
