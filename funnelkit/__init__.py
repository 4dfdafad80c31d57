"""funnelkit: robust feedback motion planning with funnel libraries.

Majumdar and Tedrake, "Robust Online Motion Planning with Regions of Finite
Time Invariance".  The offline stage (``funnelkit.offline``) builds a verified
funnel library; the online stage (``funnelkit.online``) flies with it and
reads only the library file.
"""

__version__ = "0.1.0"
