//! The driver side of [`crate::storage::rows`], once for both backends: binding a [`Value`]
//! and reading a column of a fetched row ([`StoredRow`]) over any `sqlx` database that says
//! how it stores an id ([`Dialect`]). The two schemas type their columns differently (an id
//! is TEXT on SQLite and `uuid` on PostgreSQL; a flag an INTEGER or a `boolean`; an index an
//! INTEGER or an `integer`), and the drivers absorb all of it but the id: SQLite's driver
//! binds a `bool` and an `i32` as INTEGER and reads a `bool` back from one. The dialects'
//! placeholders differ too (`?` or `$1`), which [`Dialect::params`] says.

use crate::storage::rows::{corrupt, StoredRow, Value};
use crate::storage::Result;
use sqlx::{ColumnIndex, Database, Decode, Encode, Row, Type};
use std::borrow::Cow;
use uuid::Uuid;

/// How a database stores an id, and how its statements name their parameters.
pub trait Dialect: Database {
    /// Placeholders for `n` values, comma-separated, the first of them the statement's
    /// parameter `first` (1 for the first).
    fn params(first: usize, n: usize) -> String;

    /// The id's column type as the driver binds and reads it.
    type Id;

    fn id_column(id: Uuid) -> Self::Id;

    /// The id a column holds; a malformed one is a malformed row.
    fn id_value(column: Self::Id) -> Result<Uuid>;
}

/// PostgreSQL's `uuid` columns.
impl Dialect for sqlx::Postgres {
    /// `$first` .. `$(first + n - 1)`.
    fn params(first: usize, n: usize) -> String {
        (first..first + n)
            .map(|i| format!("${i}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    type Id = Uuid;

    fn id_column(id: Uuid) -> Uuid {
        id
    }

    fn id_value(column: Uuid) -> Result<Uuid> {
        Ok(column)
    }
}

/// SQLite's TEXT ids, hyphenated.
impl Dialect for sqlx::Sqlite {
    /// `?` each: SQLite numbers them in order.
    fn params(_first: usize, n: usize) -> String {
        vec!["?"; n].join(", ")
    }

    type Id = String;

    fn id_column(id: Uuid) -> String {
        id.to_string()
    }

    fn id_value(column: String) -> Result<Uuid> {
        Uuid::parse_str(&column).map_err(|_| corrupt("id"))
    }
}

/// `INSERT INTO table (columns) VALUES (...)`: a placeholder for each of `columns` (names,
/// comma-separated), in order.
pub fn insert<DB: Dialect>(table: &str, columns: &str) -> String {
    let n = columns.split(',').count();
    format!(
        "INSERT INTO {table} ({columns}) VALUES ({})",
        DB::params(1, n)
    )
}

/// A statement of `DB` with its bound values.
pub type Query<'q, DB> = sqlx::query::Query<'q, DB, <DB as Database>::Arguments<'q>>;

/// A value the driver of `DB` can bind.
pub trait Bindable<'q, DB: Database>: 'q + Encode<'q, DB> + Type<DB> {}

impl<'q, DB: Database, T: 'q + Encode<'q, DB> + Type<DB>> Bindable<'q, DB> for T {}

/// Bind `values` in order, after what `q` has bound already.
pub fn bind<'q, DB>(q: Query<'q, DB>, values: Vec<Value<'q>>) -> Query<'q, DB>
where
    DB: Dialect,
    Option<DB::Id>: Bindable<'q, DB>,
    DB::Id: Bindable<'q, DB>,
    Cow<'q, str>: Bindable<'q, DB>,
    Option<Cow<'q, str>>: Bindable<'q, DB>,
    i64: Bindable<'q, DB>,
    i32: Bindable<'q, DB>,
    f64: Bindable<'q, DB>,
    Option<f64>: Bindable<'q, DB>,
    bool: Bindable<'q, DB>,
    Vec<u8>: Bindable<'q, DB>,
    Option<Vec<u8>>: Bindable<'q, DB>,
{
    values.into_iter().fold(q, |q, v| match v {
        Value::Id(u) => q.bind(DB::id_column(u)),
        Value::OptId(u) => q.bind(u.map(DB::id_column)),
        Value::Text(t) => q.bind(t),
        Value::OptText(t) => q.bind(t),
        Value::Int(n) => q.bind(n),
        Value::Small(n) => q.bind(n),
        Value::Real(x) => q.bind(x),
        Value::OptReal(x) => q.bind(x),
        Value::Flag(b) => q.bind(b),
        Value::Bytes(b) => q.bind(b),
        Value::OptBytes(b) => q.bind(b),
    })
}

impl<R> StoredRow for R
where
    R: Row,
    R::Database: Dialect,
    usize: ColumnIndex<R>,
    for<'r> String: Decode<'r, R::Database> + Type<R::Database>,
    for<'r> i64: Decode<'r, R::Database> + Type<R::Database>,
    for<'r> i32: Decode<'r, R::Database> + Type<R::Database>,
    for<'r> f64: Decode<'r, R::Database> + Type<R::Database>,
    for<'r> Vec<u8>: Decode<'r, R::Database> + Type<R::Database>,
    for<'r> bool: Decode<'r, R::Database> + Type<R::Database>,
    for<'r> <R::Database as Dialect>::Id: Decode<'r, R::Database> + Type<R::Database>,
{
    fn opt_text(&self, i: usize) -> Result<Option<String>> {
        Ok(self.try_get(i)?)
    }
    /// A 64-bit integer, or a 32-bit one (PostgreSQL's `integer`) widened.
    fn opt_int(&self, i: usize) -> Result<Option<i64>> {
        match self.try_get::<Option<i64>, _>(i) {
            Ok(n) => Ok(n),
            Err(_) => Ok(self.try_get::<Option<i32>, _>(i)?.map(i64::from)),
        }
    }
    fn opt_real(&self, i: usize) -> Result<Option<f64>> {
        Ok(self.try_get(i)?)
    }
    fn opt_bytes(&self, i: usize) -> Result<Option<Vec<u8>>> {
        Ok(self.try_get(i)?)
    }
    fn opt_id(&self, i: usize) -> Result<Option<Uuid>> {
        self.try_get::<Option<<R::Database as Dialect>::Id>, _>(i)?
            .map(R::Database::id_value)
            .transpose()
    }
    fn flag(&self, i: usize) -> Result<bool> {
        Ok(self.try_get(i)?)
    }
}
