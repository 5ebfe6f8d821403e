"""The portal planner under its former name (:mod:`lpopt.geometry.planning.portals`)."""

from .planning.portals import PortalPlanner

__all__ = ["PortalPlanner"]
