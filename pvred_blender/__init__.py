"""pvred_blender: extend a character's motion with PVRED (Wang et al., IEEE TIP 2021).

An extension (Blender 4.2+, blender_manifest.toml) that also loads as a legacy add-on (3.4+,
through the add-on info dictionary below). The numpy core (pvred_blender.core) never imports
bpy; the Blender modules are imported only when Blender registers the add-on, so the core works
in any Python. (No docstring or comment line may start with the dictionary's name: Blender 3.4
reads the add-on's info from the first line that does, and lists the add-on as missing when
that line is not the dictionary.)
"""
bl_info = {
    "name": "PVRED Extend Motion",
    "author": "pvred_blender developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Dope Sheet / Graph Editor > Key, 3D Viewport > Pose > Extend Motion; Sidebar > PVRED",
    "description": "Extend an armature's motion with PVRED",
    "category": "Animation",
}


def _modules():
    from . import operators, ui
    return (operators, ui)


def _load_api_package():
    """Make `import pvred_blender` find this folder when no copy is imported by that name yet.

    Installed as an extension, this package is bl_ext.<repo>.pvred_blender, while the documented
    batch API is `import pvred_blender.api`. The folder is loaded once more under the plain name
    (only this small __init__ runs twice); the operators import the API by the plain name
    (operators.py), so the API and the core exist once, whichever copy was imported first (a
    repository on PYTHONPATH, say). Aliasing this very module object instead would split:
    `from . import anim` inside the API would then resolve to bl_ext.<repo>.pvred_blender.anim.
    """
    import importlib.util
    import os
    import sys
    if __name__ == "pvred_blender" or "pvred_blender" in sys.modules:
        return
    spec = importlib.util.spec_from_file_location("pvred_blender", __file__,
                                                  submodule_search_locations=[os.path.dirname(__file__)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["pvred_blender"] = module
    spec.loader.exec_module(module)


def register():
    import bpy
    _load_api_package()
    for module in _modules():
        for cls in module.classes:
            bpy.utils.register_class(cls)
    _modules()[1].register_extras()


def unregister():
    import bpy
    _modules()[1].unregister_extras()
    for module in reversed(_modules()):
        for cls in reversed(module.classes):
            bpy.utils.unregister_class(cls)
