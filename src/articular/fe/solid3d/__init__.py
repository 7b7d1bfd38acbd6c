"""3-D finite-element contact on CalculiX: a model as data (:mod:`.deck`), the run and its
read-out with pressure recovered from stresses (:mod:`.run`), structured meshes for the
closed-form checks (:mod:`.mesh`) and the Hertz check itself (:mod:`.hertz`). Issue #11's first
increment; real-joint tet meshing, the EF-vs-FE comparison and the calibrated EF build on it."""
