//! What an `mjData` has used of its arena (stack, contacts, constraint rows), to size arenas by.

/// How much of its arena an `mjData` has used at most ([`super::Data::peak_use`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ArenaUse {
    /// Stack, in mjtNums (of the model's `nstack`).
    pub stack: usize,
    /// Contacts (of `nconmax`).
    pub contacts: usize,
    /// Scalar constraint rows (of `njmax`).
    pub constraint_rows: usize,
}

impl ArenaUse {
    /// The larger of each count.
    pub fn max(self, other: ArenaUse) -> ArenaUse {
        ArenaUse {
            stack: self.stack.max(other.stack),
            contacts: self.contacts.max(other.contacts),
            constraint_rows: self.constraint_rows.max(other.constraint_rows),
        }
    }
}
