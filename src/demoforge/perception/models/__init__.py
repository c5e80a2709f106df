"""The models of perception: the detector and segmenter interfaces and their transformers models.

:mod:`.detect` defines the interfaces; :mod:`.grounding_dino` and :mod:`.sam` implement them.
Importing this package loads no transformers or torch.
"""
