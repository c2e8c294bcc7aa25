"""Scenes of the benchmarks by name: ``clutterN`` (``generate.clutter_scene(N, seed=seed)``),
a hard case of ``mdmp_drake.hard_scenes``, a bundled scene (``mdmp_drake.scenes``), and any of
them as ``NAME:discs``, its bounding-disc cover (``discs.scene_with_disc_covers``). The package
is imported on the first call, so that a benchmark measuring its own memory sees it there."""


def load(name: str, seed: int = 0):
    from mdmp_drake import hard_scenes, scenes
    from mdmp_drake.discs import scene_with_disc_covers
    from mdmp_drake.generate import clutter_scene

    base, _, variant = name.partition(":")
    if variant not in ("", "discs"):
        raise ValueError(f"unknown scene variant {variant!r} in {name!r} (known: discs)")
    if base in hard_scenes.SCENES:
        scene = hard_scenes.SCENES[base]()
    elif base.startswith("clutter"):
        scene = clutter_scene(int(base[len("clutter"):]), seed=seed)
    else:
        scene = scenes.load(base)
    return scene_with_disc_covers(scene) if variant == "discs" else scene
