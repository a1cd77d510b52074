"""The names and default grids of the bench modes: light, so that ``mskqp``'s argument
parser reads them without importing the runners (and scipy through them)."""

PEERS = ("mskqp", "slsqp", "opensim")  # mskqp, the classical NLP (SLSQP) and OpenSim 4.6

# the scaling study: chain lengths, MTUs per joint, frames of the size series, the frames
# series and its model
DEFAULT_BODIES = (2, 5, 10, 20, 50)
DEFAULT_PER_JOINT = (2, 10)
DEFAULT_SIZE_FRAMES = 201
DEFAULT_FRAMES = (100, 1000, 10000, 100000)
DEFAULT_FRAMES_MODEL = "chain:bodies=2,mtus=4"
