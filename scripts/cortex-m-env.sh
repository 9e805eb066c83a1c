# shellcheck shell=bash
# Sourced by the Cortex-M scripts: `thumb_cargo TARGET ARGS...` runs cargo for a bare-metal
# target. With rustup's target installed it is plain `cargo --target`; otherwise it uses Debian's
# rust-web toolchain (Rust 1.96, LLVM 22, std sources) and builds `core` from source
# (-Zbuild-std), installing the packages first if they are missing (needs root or sudo).

DEBIAN_RUST_PKGS="rustc-web cargo-web rust-web-src rust-web-llvm lld-22"

apt_install() {
    local sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo ">> installing: $*" >&2
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "$@" >&2 \
        || { $sudo apt-get update >&2 && $sudo env DEBIAN_FRONTEND=noninteractive \
             apt-get install -y --no-install-recommends "$@" >&2; }
}

have_rustup_target() {
    command -v rustup >/dev/null 2>&1 && rustup target list --installed 2>/dev/null | grep -qx "$1"
}

ensure_debian_rust() {
    if [ ! -x /usr/bin/rustc ] || [ ! -x /usr/bin/cargo ] || [ ! -d /usr/lib/rustlib/src/rust ] \
        || ! command -v ld.lld-22 >/dev/null 2>&1; then
        # shellcheck disable=SC2086
        apt_install $DEBIAN_RUST_PKGS
    fi
}

thumb_cargo() {
    local target=$1
    shift
    if have_rustup_target "$target"; then
        cargo "$@" --target "$target"
    else
        ensure_debian_rust
        RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 /usr/bin/cargo "$@" --target "$target" \
            -Zbuild-std=core
    fi
}
