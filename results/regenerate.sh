#!/bin/sh
# Renders every scene under scenes/ into results/: scenes/default.toml -> results/default.png,
# scenes/NAME.toml -> results/scenes/NAME.png, scenes/moving/NAME.toml ->
# results/scenes/moving/NAME.png. Works from a clean checkout (it builds first); run it from
# anywhere. Renders are deterministic (same scene and seed, same bits at any thread count), so
# rerunning it on an unchanged tree leaves `git status` clean.
set -eu
cd "$(dirname "$0")/.."

cargo build --release --quiet

render() {
    echo "$1 -> $2"
    mkdir -p "$(dirname "$2")"
    cargo run --release --quiet -- render "$1" -o "$2" --quiet
}

find scenes -name '*.toml' | LC_ALL=C sort | while read -r scene; do
    case "$scene" in
        scenes/default.toml) out=results/default.png ;;
        *) out="results/${scene%.toml}.png" ;;
    esac
    render "$scene" "$out"
done
