# One piezoresistive (PzR) taxel array, as read. No header: it lives inside PzrFrame.
#
# pressures[r * cols + c] is taxel (row r, column c). Row index runs along the phalanx
# (toward the fingertip), column index across it (see the pad geometry in the README of
# rsc_description). Invariant: len(pressures) == rows * cols.

string pad_name           # e.g. "f2_intermediate"
string link               # URDF link carrying the pad, e.g. "f2_intermediate"
uint16 rows               # taxel rows (8 on the RSC pads)
uint16 cols               # taxel columns (8 on the RSC pads)
float32 pitch             # [m] taxel centre-to-centre distance, along the pad surface
float32[] pressures       # [kPa] gauge pressure of each taxel, row-major
