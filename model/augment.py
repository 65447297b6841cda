"""Left-right mirrored training motion (data augmentation, --mirror); the mirroring itself is
pvred_blender/core/mirror.py."""
from pvred_blender.core.mirror import mirror_frames, mirror_permutation

from .data import Sequence


def with_mirrored(sequences, skeleton):
    """The sequences followed by their mirrored copies (names end in '/mirrored')."""
    perm = mirror_permutation(skeleton)
    return list(sequences) + [Sequence(s.name + "/mirrored", s.action, mirror_frames(skeleton, s.frames, perm))
                              for s in sequences]
