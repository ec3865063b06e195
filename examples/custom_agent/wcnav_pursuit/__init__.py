"""wcnav_pursuit — an example agent package for wcnav (registered as ``[agent] kind = "pursuit"``)."""
from wcnav_pursuit.agent import Params, Pursuit, make_agent

__all__ = ["Params", "Pursuit", "make_agent"]
__version__ = "0.1.0"
