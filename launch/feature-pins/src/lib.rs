//! No code: a build-time pin of dependency features.
//!
//! Cargo unifies the features of a dependency over the targets it builds. `cargo test` builds
//! the dev-dependencies too (proptest, criterion), and they turn on features of crates the
//! pipeline shares with them (`rand`, `rustix`, `zerocopy`, `regex-syntax`, `regex-automata`).
//! Without this crate the first `cargo test` after `cargo build` recompiles every crate above
//! those in the graph: the whole pipeline, 62 crates. The `uwbnav` command depends on this
//! crate, so `cargo build --release --workspace`, `cargo run --release` and `cargo test
//! --release --workspace` all see one feature set and compile each dependency once. The
//! manifest names, per feature, the dev-dependency that needs it.
