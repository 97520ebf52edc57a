//! The schema migrations, compiled into the binary: one [`Migrator`] per kind of database
//! (the SQLite deployment, clinic catalog and patient files, and the PostgreSQL schema).
//!
//! **Why not `sqlx::migrate!`:** that macro is all the service used of sqlx's `macros`
//! feature, and the feature builds sqlx a second time for the compiler (its proc macro links
//! sqlx-core with both drivers, and so the C of SQLite, in the build profile), which cost a
//! fresh `cargo test` and `cargo build --release` minutes on a 2-core machine. The build
//! script (`build.rs`) lists the files as the macro would; here each becomes the same
//! [`Migration`] the macro makes: version and description from the file name (`0003_robot_jobs.sql`
//! is version 3, "robot jobs"), the text as it is, its SHA-384 checksum, and no transaction
//! when it starts with `-- no-transaction`. A test checks every one against what sqlx itself
//! reads from the folder, so databases migrated before keep their recorded checksums.

use sqlx::migrate::{Migration, MigrationType, Migrator};
use std::borrow::Cow;
use std::sync::LazyLock;

/// One migration file as the build script embeds it.
pub struct Embedded {
    pub version: i64,
    pub description: &'static str,
    pub sql: &'static str,
}

mod files {
    use super::Embedded;
    include!(concat!(env!("OUT_DIR"), "/migrations.rs"));
}

/// The deployment database of the SQLite backend (operators, clinics, keys).
pub static DEPLOYMENT: LazyLock<Migrator> = LazyLock::new(|| migrator(files::DEPLOYMENT));
/// A clinic's catalog database of the SQLite backend.
pub static CATALOG: LazyLock<Migrator> = LazyLock::new(|| migrator(files::CATALOG));
/// A patient's own database of the SQLite backend.
pub static PATIENT: LazyLock<Migrator> = LazyLock::new(|| migrator(files::PATIENT));
/// The one schema of the PostgreSQL backend.
pub static POSTGRES: LazyLock<Migrator> = LazyLock::new(|| migrator(files::POSTGRES));

fn migrator(files: &'static [Embedded]) -> Migrator {
    let migrations = files
        .iter()
        .map(|f| {
            Migration::new(
                f.version,
                Cow::Borrowed(f.description),
                MigrationType::Simple,
                Cow::Borrowed(f.sql),
                f.sql.starts_with("-- no-transaction"),
            )
        })
        .collect();
    // The struct literal is what `sqlx::migrate!` expands to (`Migrator::new` only reads a
    // folder at run time); the default keeps sqlx's locking and per-migration transactions.
    Migrator {
        migrations: Cow::Owned(migrations),
        ..Migrator::DEFAULT
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// Every embedded migration is the one sqlx reads from its folder: same versions,
    /// descriptions, text, checksums and transaction mode, in the same order.
    #[tokio::test]
    async fn embedded_migrations_are_what_sqlx_reads_from_the_folders() {
        for (set, embedded) in [
            ("deployment", &*DEPLOYMENT),
            ("catalog", &*CATALOG),
            ("patient", &*PATIENT),
            ("postgres", &*POSTGRES),
        ] {
            let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("migrations")
                .join(set);
            let read = Migrator::new(dir).await.expect("sqlx reads the folder");
            let ours: Vec<_> = embedded.iter().collect();
            let theirs: Vec<_> = read.iter().collect();
            assert_eq!(ours.len(), theirs.len(), "{set}: migration count");
            assert!(!ours.is_empty(), "{set}: no migrations embedded");
            for (a, b) in ours.iter().zip(&theirs) {
                assert_eq!(a.version, b.version, "{set}");
                assert_eq!(a.description, b.description, "{set} {}", a.version);
                assert_eq!(a.sql, b.sql, "{set} {}", a.version);
                assert_eq!(a.checksum, b.checksum, "{set} {}", a.version);
                assert_eq!(a.no_tx, b.no_tx, "{set} {}", a.version);
                assert_eq!(a.migration_type, b.migration_type, "{set} {}", a.version);
            }
        }
    }
}
