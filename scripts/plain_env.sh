# Sourced by the scripts that start the Blender binary: `plain_env CMD ...` runs CMD without the project's
# virtual environment (no VIRTUAL_ENV, PYTHONPATH or PYTHONHOME, and $ROOT/.venv/bin taken off PATH), the way a
# user's Blender runs. Debian's Blender embeds the system libpython, which would otherwise take .venv as its prefix
# (it looks for python3 on PATH) and import the project's torch and pxr in-process.
plain_env() {
    local path
    path="$(printf '%s' "$PATH" | tr ':' '\n' | grep -v -x -F "$ROOT/.venv/bin" | paste -sd: -)"
    env -u VIRTUAL_ENV -u PYTHONPATH -u PYTHONHOME PATH="$path" "$@"
}
