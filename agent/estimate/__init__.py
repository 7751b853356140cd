"""What a robot believes about the field: the GP and its untrained variant, the grid, the
Voronoi cell, peaks, DIAS+'s source mixture and the acquisition functions of the baselines."""
