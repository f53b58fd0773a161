//! Scratch space the layers above the database keep per handle between queries: the search's
//! targets with the rows built so far, the planner's statistics. The database layer knows
//! none of their types (it sits below them); it only drops them all before every write,
//! because a search's entry holds a read snapshot, and a live snapshot keeps the pages later
//! commits free from being reused.

use std::any::Any;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Values by key, any type each.
#[derive(Clone, Default)]
pub struct Scratch(Arc<Mutex<HashMap<&'static str, Arc<dyn Any + Send + Sync>>>>);

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |m| m.len());
        write!(f, "Scratch({n} entries)")
    }
}

impl Scratch {
    /// The value kept under `key`, if it is a `T`.
    pub fn get<T: Any + Send + Sync>(&self, key: &'static str) -> Option<Arc<T>> {
        let v = self.lock().get(key)?.clone();
        v.downcast::<T>().ok()
    }

    /// Keeps `value` under `key`, replacing what was there.
    pub fn put<T: Any + Send + Sync>(&self, key: &'static str, value: Arc<T>) {
        self.lock().insert(key, value);
    }

    /// Drops everything.
    pub fn clear(&self) {
        // Dropped outside the lock: a value's drop may take time (a snapshot's release).
        let old = std::mem::take(&mut *self.lock());
        drop(old);
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<&'static str, Arc<dyn Any + Send + Sync>>> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_come_back_by_key_and_type_and_leave_on_clear() {
        let s = Scratch::default();
        s.put("n", Arc::new(7u32));
        assert_eq!(s.get::<u32>("n").as_deref(), Some(&7));
        assert!(s.get::<String>("n").is_none(), "another type");
        s.clear();
        assert!(s.get::<u32>("n").is_none());
    }
}
