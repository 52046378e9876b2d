"""What a fit produces: fit.json and fit.png, colour, the parameter library, renderer exports and EXR tables."""

from naraehon_fit.outputs.report import delta_e2000 as delta_e2000
from naraehon_fit.outputs.save import export as export, save_fit as save_fit, write_fit as write_fit
from naraehon_fit.outputs.scene import Scene as Scene, load_scene as load_scene
