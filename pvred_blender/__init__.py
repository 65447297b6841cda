"""pvred_blender: extend a character's motion with PVRED (Wang et al., IEEE TIP 2021).

The numpy core (pvred_blender.core) never imports bpy; the Blender layer is added by the
extension issue.
"""
bl_info = {
    "name": "PVRED Extend Motion",
    "author": "pvred_blender developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Dope Sheet > Key > Extend Motion",
    "description": "Extend an armature's motion with the PVRED motion-prediction network",
    "category": "Animation",
}
