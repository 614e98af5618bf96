//! Small Arrow helpers shared by the table modules: field constructors with explicit
//! nullability (non-null list children, which every reader maps the same way) and typed column
//! lookups that fail with the column's name.

use std::sync::Arc;

use arrow::array::RecordBatch;
use arrow::datatypes::{DataType, Field, FieldRef};

use crate::tables::TableError;

pub(crate) fn f(name: &str, dt: DataType, nullable: bool) -> Field {
    Field::new(name, dt, nullable)
}

/// The non-null child field of a list.
pub(crate) fn item(dt: DataType) -> FieldRef {
    Arc::new(Field::new("item", dt, false))
}

pub(crate) fn fsl(dt: DataType, n: i32) -> DataType {
    DataType::FixedSizeList(item(dt), n)
}

pub(crate) fn list(dt: DataType) -> DataType {
    DataType::List(item(dt))
}

/// A column of the expected Arrow type, or an error naming it.
pub(crate) fn col<'a, T: 'static>(
    b: &'a RecordBatch,
    column: &'static str,
    expected: &'static str,
) -> Result<&'a T, TableError> {
    b.column_by_name(column)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or(TableError::Column { column, expected })
}
