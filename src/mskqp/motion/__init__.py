"""Driver motion laws: θ(t), θ̇(t), θ̈(t) of each prescribed coordinate, from a law or
from a recorded table (:mod:`.processing`)."""
