"""The simulation wing: synthetic ColoRadar-like recordings of procedural scenes.

:mod:`.scenes` (one module per scene kind, materials, trajectories) and :mod:`.raycast` describe the
world; :mod:`.radar` (scatterers, multipath, noise) with :mod:`.signal` (the TDM-MIMO cube of
point scatterers) and :mod:`.lidar` sense it; :mod:`.sequence` moves the rig through a scene and
stamps every sensor; :mod:`.sources` simulates planned sequences into a prepared dataset or into
bags and export folders; :mod:`.point_targets` gives ideal point-target cubes for DSP tests.
Nothing here imports ROS; ``data/`` never imports this package (the dataset does not depend on
how its frames were made).
"""
