"""The window's geometry, without Drake: the bodies' exact signed distances to the wall
(``clearance``) and the rules of the pass (``passage``: where it ends, the balanced altitude)."""
