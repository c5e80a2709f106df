"""Rigid registration of point clouds: global (RANSAC on FPFH features), then ICP.

:mod:`.base` holds the types every backend shares, :mod:`.register` the pipeline, and
:mod:`.open3d_backend` and :mod:`.numpy_backend` (with :mod:`.features`) its two backends.
"""
