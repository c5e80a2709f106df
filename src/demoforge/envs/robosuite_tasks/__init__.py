"""The MimicGen-style tasks on robosuite 1.5: mug cleanup, kitchen and coffee.

Our own models, built from primitives (boxes, cylinders, hinge and slide joints); MimicGen's
environments and assets are not used. Importing a task module imports robosuite and MuJoCo.
"""
