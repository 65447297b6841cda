"""Install the built zip the way a user does and run the operator from the installed copy.

blender -b --factory-startup --python install_check.py -- ZIP MODEL OUT.json [early]  (3.4: legacy add-on)
python install_check.py ZIP MODEL OUT.json [early]                                     (bpy 4.5 / 5.0: extension)

early: import pvred_blender.api before installing (with a repository copy on PYTHONPATH, that
copy is then the one imported first). Either way the operators and the API must be one package.
"""
import json
import os
import sys
import traceback

import bpy


def one_package(module):
    """The operators call the very API module batch mode imports: one copy of the package."""
    import pvred_blender.api as api
    operators = sys.modules[module + ".operators"]
    assert operators.api is api, (operators.api.__file__, api.__file__)
    copies = sorted(name for name in sys.modules if name.endswith("pvred_blender.core.errors"))
    assert len(copies) == 1, copies
    try:
        api.extend_motion(None, 5)
    except operators.PVREDError as err:  # the class the operator catches
        return {"api_file": api.__file__, "api_error": str(err)}
    raise AssertionError("extend_motion(None) did not raise the operators' PVREDError")


def main(zip_path, model, out, early=""):
    result = {"version": bpy.app.version_string}
    try:
        if early:
            import pvred_blender.api as api_first  # the point: imported before the add-on exists
            result["imported_first"] = api_first.__file__
        if bpy.app.version >= (4, 2, 0):
            r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
            module = "bl_ext.user_default.pvred_blender"
        else:
            r = bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
            bpy.ops.preferences.addon_enable(module="pvred_blender")
            module = "pvred_blender"
            import addon_utils  # what Preferences > Add-ons lists: the info Blender reads from the file
            listed = {m.__name__: m for m in addon_utils.modules(refresh=True)}
            assert "pvred_blender" in listed, sorted(listed)
            info = addon_utils.module_bl_info(listed["pvred_blender"])
            result["listed"] = {"name": info["name"], "category": info["category"]}
        assert r == {"FINISHED"}, r
        assert module in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
        installed = sys.modules[module]
        assert os.path.isfile(os.path.join(os.path.dirname(installed.__file__), "samples", "cmu_walking_5.txt.gz"))
        import pvred_blender.api as api  # the batch-mode import works for an installed extension
        from pvred_blender.core import clips
        bpy.context.scene.render.fps = 25
        obj = api.create_armature(model)
        bpy.context.view_layer.objects.active = obj
        sample_path = os.path.join(os.path.dirname(installed.__file__), "samples", "cmu_walking_5.txt.gz")
        api.keyframe_clip(obj, clips.read_clip(sample_path, 117)[::2][:60], model)
        r = bpy.ops.pvred.extend_motion(model="FILE", model_path=model, frames=5)
        assert r == {"FINISHED"}, r
        result.update(one_package(module))
        result["module"] = module
        result["ok"] = True
    except Exception:
        result["ok"] = False
        result["error"] = traceback.format_exc()
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(*args)
    sys.stdout.flush()
    os._exit(0)
