"""pvred_blender: extend a character's motion with PVRED (Wang et al., IEEE TIP 2021).

An extension (Blender 4.2+, blender_manifest.toml) that also loads as a legacy add-on (3.4+,
bl_info). The numpy core (pvred_blender.core) never imports bpy; the Blender modules are
imported only when Blender registers the add-on, so the core works in any Python.
"""
bl_info = {
    "name": "PVRED Extend Motion",
    "author": "pvred_blender developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Dope Sheet / Graph Editor > Key > Extend Motion; Sidebar > PVRED",
    "description": "Extend an armature's motion with the PVRED motion-prediction network",
    "category": "Animation",
}


def _modules():
    from . import operators, ui
    return (operators, ui)


def register():
    import sys

    import bpy
    # Installed as an extension the package is bl_ext.<repo>.pvred_blender; the documented batch
    # API is `import pvred_blender.api`, so make that name find this package.
    sys.modules.setdefault("pvred_blender", sys.modules[__name__])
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
