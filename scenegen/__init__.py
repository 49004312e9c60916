"""scenegen: PyBullet scenes of daily objects in boxes or rooms, written in fetchlab's dataset
contract (see ``scenegen.dataset``)."""
__version__ = "0.1.0"
