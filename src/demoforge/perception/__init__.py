"""Perception (paper §III-F): RGB-D frames → object poses per frame.

The LLM names the objects (:mod:`~demoforge.perception.objects`); a detector and a
segmenter (:mod:`~demoforge.perception.models`) mask them (:mod:`~demoforge.perception.masks`);
masked depth becomes world-frame clouds (:mod:`~demoforge.perception.cameras`); each object's
first usable cloud is its reference and later poses come from registration
(:mod:`~demoforge.perception.registration`, :mod:`~demoforge.perception.track`).
:func:`~demoforge.perception.pipeline.perceive_episode` runs it all. Importing this package
loads no open3d, transformers or torch.
"""
