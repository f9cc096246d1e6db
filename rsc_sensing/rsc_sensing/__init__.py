"""PzE stream conditioning and spectral features; PzR contact estimation with forward kinematics."""
