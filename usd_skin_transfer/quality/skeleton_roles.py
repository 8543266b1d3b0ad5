"""Humanoid joint roles (upper arm, thigh, spine ...) recognised from joint names.

Joints are recognised by their leaf name (case-insensitive, any ``ns:`` prefix
dropped) in the common humanoid naming styles:

* Mixamo / Ready Player Me: ``LeftArm LeftForeArm LeftUpLeg LeftLeg Spine
  Spine1 Spine2 Neck``, also namespaced. USD names cannot hold ``:``, so
  Mixamo's ``mixamorig:LeftArm`` arrives as ``mixamorig_LeftArm`` (or
  ``mixamorig1_``, ``mixamorig2_`` ...);
* VRM humanoid: ``leftUpperArm leftLowerArm leftUpperLeg leftLowerLeg spine
  chest upperChest neck``, and its snake_case form ``upper_arm_L lower_leg_R``;
  VRoid's ``J_Bip_L_UpperArm J_Bip_C_Spine``;
* Unreal: ``upperarm_l lowerarm_l thigh_l calf_l spine_01.. neck_01``;
* ``L_`` / ``R_`` prefixes or ``_L`` / ``_R`` suffixes (``L_UpperArm L_Elbow
  L_Hip L_Knee``, ``UpperArm_L`` ...), with ``C_`` for the centre; 3ds Max's
  ``Bip01_L_UpperArm``, Character Creator's ``CC_Base_L_Upperarm``, Rigify's
  ``DEF_upper_arm_L``.

Known rig prefixes (:data:`RIG_PREFIX`) are dropped from every leaf; a leading
``token_`` that most joints share (a rig's own namespace, ``Armature_``) is tried
dropped too, and kept dropped when it finds more roles.

When several joints fit a role, the first name in the role's list wins, then
the joint nearest the root.
"""

import collections
import re

import numpy as np

#: Sided base names (side token removed, ``_`` and ``.`` dropped) per role.
_SIDED_ROLES = {
    "upperarm": ("arm", "upperarm"),
    "forearm": ("forearm", "lowerarm", "elbow"),
    "thigh": ("upleg", "upperleg", "thigh", "hip"),
    "calf": ("leg", "lowerleg", "calf", "knee", "shin"),
}
_HIPS = ("hips", "pelvis", "hip", "root")
_HEAD = ("head",)
_SPINE = re.compile(r"^(spine\d*|chest|upperchest)$")
_NECK = re.compile(r"^neck\d*$")
#: Rig namespaces dropped from every leaf name (lower case; ``mixamorig7_``, ``bip01_`` ...).
RIG_PREFIX = re.compile(r"^(?:mixamorig\d*|bip\d+|cc_base|j_bip|def)[_:.\-\s]")
#: Leading tokens that are sides or the centre, never a namespace to drop.
_SIDE_TOKENS = ("l", "r", "c", "left", "right", "center", "centre")
_SIDE_PATTERNS = (
    (re.compile(r"^c[_.](.+)$"), ""),
    (re.compile(r"^left[_.]?(.+)$"), "L"),
    (re.compile(r"^right[_.]?(.+)$"), "R"),
    (re.compile(r"^l[_.](.+)$"), "L"),
    (re.compile(r"^r[_.](.+)$"), "R"),
    (re.compile(r"^(.+)[_.]l$"), "L"),
    (re.compile(r"^(.+)[_.]r$"), "R"),
)


def leaf_key(joint_path, prefix=""):
    """Normalise a joint path to ``(side, base)`` for role matching.

    Parameters
    ----------
    joint_path : str
        Joint path such as ``"Hips/Spine/mixamorig_LeftArm"``.
    prefix : str
        A lower-case namespace to drop too (:func:`shared_prefix`).

    Returns
    -------
    side : str
        ``"L"``, ``"R"`` or ``""``.
    base : str
        Lower-case leaf name without namespace, rig prefix, side token, ``_`` and ``.``.
    """
    leaf = RIG_PREFIX.sub("", _leaf(joint_path))
    if prefix and leaf.startswith(prefix) and len(leaf) > len(prefix):
        leaf = leaf[len(prefix):]
    for pattern, side in _SIDE_PATTERNS:
        m = pattern.match(leaf)
        if m:
            return side, re.sub(r"[_.\s]", "", m.group(1))
    return "", re.sub(r"[_.\s]", "", leaf)


def _leaf(joint_path):
    """Lower-case leaf name of a joint path, any ``ns:`` prefix dropped."""
    return str(joint_path).split("/")[-1].split(":")[-1].lower()


def shared_prefix(joint_names):
    """A leading ``token_`` most joints share (a rig's namespace), or ``""``.

    Parameters
    ----------
    joint_names : sequence of str

    Returns
    -------
    str
        Lower case, with its separator; empty when no token is shared by half
        the joints or the shared one is a side (``L_``).
    """
    leaves = [RIG_PREFIX.sub("", _leaf(n)) for n in joint_names]
    heads = (re.match(r"^[a-z0-9]+[_.]", leaf) for leaf in leaves)
    tokens = collections.Counter(m.group(0) for m in heads if m)
    if not tokens:
        return ""
    token, count = tokens.most_common(1)[0]
    return token if count * 2 >= len(leaves) and token[:-1] not in _SIDE_TOKENS else ""


def _depths(parents):
    """Number of ancestors of every joint; (J,) int array."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for j in topological_order(parents):
        depth[j] = 0 if parents[j] < 0 else depth[parents[j]] + 1
    return depth


def topological_order(parents):
    """Joint indices ordered so that parents come before children.

    Parameters
    ----------
    parents : (J,) int array
        Parent index per joint, -1 for roots.

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        The parents contain a cycle.
    """
    parents = np.asarray(parents, dtype=np.int64)
    order, placed = [], np.zeros(len(parents), dtype=bool)
    while len(order) < len(parents):
        ready = [j for j in range(len(parents)) if not placed[j]
                 and (parents[j] < 0 or placed[parents[j]])]
        if not ready:
            raise ValueError("joint parents contain a cycle")
        order.extend(ready)
        placed[ready] = True
    return order


def find_roles(joint_names, parents):
    """Map body roles to joint indices by name.

    Parameters
    ----------
    joint_names : (J,) sequence of str
        Joint paths (or names).
    parents : (J,) int array
        Parent index per joint, -1 for roots.

    Returns
    -------
    dict[str, int]
        Keys among ``upperarm_L/R, forearm_L/R, thigh_L/R, calf_L/R, hips,
        head, spine, chest, neck``; a role that is not found is absent.
    """
    depth = _depths(parents)
    roles = _roles([leaf_key(n) for n in joint_names], parents, depth)
    prefix = shared_prefix(joint_names)
    if prefix:
        other = _roles([leaf_key(n, prefix) for n in joint_names], parents, depth)
        if len(other) > len(roles):
            roles = other
    return roles


def _roles(keys, parents, depth):
    """Roles from ``leaf_key`` results (see :func:`find_roles`)."""
    roles = {}
    for role, bases in _SIDED_ROLES.items():
        for side in "LR":
            hits = [j for j, k in enumerate(keys) if k[0] == side and k[1] in bases]
            if hits:
                roles[f"{role}_{side}"] = min(hits, key=lambda j: (bases.index(keys[j][1]), depth[j]))
    for side in "LR":   # SMPL-like "L_Shoulder" is the upper arm: take the forearm's parent
        fore = roles.get(f"forearm_{side}")
        if f"upperarm_{side}" not in roles and fore is not None and parents[fore] >= 0:
            roles[f"upperarm_{side}"] = int(parents[fore])
    roles.update(_unsided_roles(keys, depth))
    return roles


def _unsided_roles(keys, depth):
    """Roles of the torso chain (hips, head, spine, chest, neck) from ``leaf_key`` results."""
    roles = {}
    unsided = [(j, base) for j, (side, base) in enumerate(keys) if not side]
    for role, names in (("hips", _HIPS), ("head", _HEAD)):
        hits = [j for j, base in unsided if base in names]
        if hits:
            roles[role] = min(hits, key=lambda j: (names.index(keys[j][1]), depth[j]))
    spine = sorted((j for j, base in unsided if _SPINE.match(base)), key=lambda j: depth[j])
    if spine:
        roles["spine"] = spine[0]
        chest = [j for j in spine if keys[j][1] == "chest"]
        if chest or len(spine) > 1:
            roles["chest"] = chest[0] if chest else spine[1]
    neck = sorted((j for j, base in unsided if _NECK.match(base)), key=lambda j: depth[j])
    if neck:
        roles["neck"] = neck[0]
    return roles


def hand_roles(joint_names, parents, roles):
    """Children of the forearms (hands), for the direction of the forearm bones.

    Parameters
    ----------
    joint_names : (J,) sequence of str
    parents : (J,) int array
    roles : dict[str, int]
        Output of :func:`find_roles`.

    Returns
    -------
    dict[str, int]
        ``_hand_L`` / ``_hand_R`` (underscored: not body roles) -> joint index;
        a joint named hand or wrist is preferred over another child.
    """
    out = {}
    for s in "LR":
        fore = roles.get(f"forearm_{s}")
        kids = [j for j in range(len(parents)) if parents[j] == fore] if fore is not None else []
        if kids:
            named = [j for j in kids if leaf_key(joint_names[j])[1] in ("hand", "wrist")]
            out[f"_hand_{s}"] = (named or kids)[0]
    return out


__all__ = ["leaf_key", "find_roles", "hand_roles", "shared_prefix", "topological_order"]
