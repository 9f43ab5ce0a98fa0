"""The digital twin (appendix A): templates, the layout file, disturbed copies, sample halls.

    from ess.world import load_layout, disturb_layout, make_template
    layout = load_layout("config/worlds/factory_hall.csv")

Building a layout into meshes, clouds and voxels lives in `ess.world.build`; Gazebo SDF
import/export in `ess.world.sdf_*`.
"""

from .disturb import ExplicitShift, disturb_layout, explicit_shifts_like_thesis
from .layout import Layout, Placement, load_layout, save_layout
from .templates import load_template, make_template, template_kind, template_names

__all__ = ["ExplicitShift", "Layout", "Placement", "disturb_layout", "explicit_shifts_like_thesis",
           "load_layout", "load_template", "make_template", "save_layout", "template_kind",
           "template_names"]
