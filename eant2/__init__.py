"""EANT2: Evolutionary Acquisition of Neural Topologies, version 2.

Siebel, Krause & Sommer, "Efficient Learning of Neural Networks with Evolutionary Algorithms",
DAGM 2007. The library runs without tracking: nothing here imports MLflow, the pipelines or
the baseline methods.
"""

__version__ = "0.1.0"
