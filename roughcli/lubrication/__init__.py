"""Mixed-lubrication inputs from a solved contact (SPEC Sec. 13).

One module per quantity: :mod:`.flow` (Patir-Cheng pressure and shear flow factors by a
finite-volume Reynolds solve on the deformed gap, and the percolation point).
"""
