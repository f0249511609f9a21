"""``dextac_replay``: a scripted policy that replays a taught DexTac action sequence open-loop (the
teacher-replay baseline of the eval). Submodules load lazily."""
