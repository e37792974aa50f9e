"""Mixed-lubrication inputs from a solved contact (SPEC Sec. 13), one module per quantity:
:mod:`.laws` (asperity contact laws: F_n, the Greenwood-Tripp and power fits),
:mod:`.conductance` (contact conductance C = k_h K / E*) and :mod:`.flow` (Patir-Cheng
pressure and shear flow factors by a finite-volume Reynolds solve on the deformed gap, and
the percolation point).
"""
