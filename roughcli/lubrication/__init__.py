"""Mixed-lubrication inputs from a solved contact (SPEC Sec. 13): contact laws, conductance."""
