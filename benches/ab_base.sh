# Sourced by the A/B scripts (ab.sh, ab_gas.sh, ab_dem.sh):
#   ab_base_worktree ROOT WORK BASE_REV
# checks BASE_REV out into WORK/base (detached; the caller's trap removes
# it) with the compiler flags of the working tree: a base from before
# .cargo/config.toml (target-cpu=native) gets the working tree's file, so
# that both builds differ only in their code.
ab_base_worktree() {
    git -C "$1" worktree add -q --detach "$2/base" "$3"
    if [ ! -f "$2/base/.cargo/config.toml" ] && [ -f "$1/.cargo/config.toml" ]; then
        mkdir -p "$2/base/.cargo" && cp "$1/.cargo/config.toml" "$2/base/.cargo/"
    fi
}
