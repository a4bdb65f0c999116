# Sourced by scripts/setup and scripts/test with $root set: sets `launcher` to the CMake options
# that compile through ccache when it is there and its cache folder can be written (else empty).
# Paths are taken relative to the clone, so that a fresh clone in another folder on a machine
# that built the project before compiles only what changed; a file whose command line names the
# clone's own paths (a test that runs build/app/efase) is compiled again, as it must be.
launcher=()
cache_dir=$(ccache -k cache_dir 2>/dev/null || true)
if [[ -n "$cache_dir" ]] && mkdir -p "$cache_dir" 2>/dev/null && [[ -w "$cache_dir" ]]; then
  export CCACHE_BASEDIR="$root" CCACHE_NOHASHDIR=true
  launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
