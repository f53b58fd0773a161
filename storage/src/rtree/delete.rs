//! Deletion with condense-tree (Guttman): the entry is found by descending only into children
//! whose rectangle contains it (so a delete reads O(log N) pages on typical data, unlike a
//! full scan), removed, and every node left below [`min_fill`] on the path is dissolved and
//! its entries reinserted at their level.

use super::search::all_entries;
use super::{Entry, Node, Payload, Rect, min_fill, read_node};
use crate::db::WriteTxn;
use crate::error::{PageId, Result};
use crate::format::Root;
use crate::page::PageKind;

enum Deleted {
    /// The subtree's node was dissolved (or emptied).
    Removed,
    /// The subtree now lives at `page` with this MBR.
    Kept(PageId, Rect),
}

impl WriteTxn {
    fn delete_at(
        &mut self,
        page: PageId,
        level: u32,
        target: &Entry,
        is_root: bool,
        orphans: &mut Vec<(Entry, u32)>,
    ) -> Result<Option<Deleted>> {
        let dims = self.tree_dims();
        let mut node = read_node(self, page, level, dims)?;
        if level == 0 {
            let same_bits = |a: &Rect, b: &Rect| {
                a.bounds().len() == b.bounds().len()
                    && a.bounds()
                        .iter()
                        .zip(b.bounds())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            };
            let Some(i) = node
                .entries
                .iter()
                .position(|e| e.data == target.data && same_bits(&e.rect, &target.rect))
            else {
                return Ok(None);
            };
            node.entries.remove(i);
        } else {
            let mut found = false;
            for i in 0..node.entries.len() {
                if !node.entries[i].rect.contains(&target.rect) {
                    continue;
                }
                match self.delete_at(node.entries[i].child(), level - 1, target, false, orphans)? {
                    None => continue,
                    Some(Deleted::Removed) => {
                        node.entries.remove(i);
                    }
                    Some(Deleted::Kept(p, r)) => node.entries[i] = Entry::branch(r, p),
                }
                found = true;
                break;
            }
            if !found {
                return Ok(None);
            }
        }
        if node.entries.is_empty() || (!is_root && node.entries.len() < min_fill(dims)) {
            self.free(page);
            orphans.extend(node.entries.into_iter().map(|e| (e, level)));
            return Ok(Some(Deleted::Removed));
        }
        let (id, _) = self.cow(page, PageKind::RtreeNode)?;
        let r = self.write_rnode(
            id,
            Node {
                level,
                entries: node.entries,
            },
        )?;
        Ok(Some(Deleted::Kept(r.page, r.mbr)))
    }

    /// Deletes one entry equal to `(rect, payload)`; returns false if there was none.
    pub fn rtree_delete(&mut self, rect: &Rect, payload: &Payload) -> Result<bool> {
        let root = self.meta.rtree;
        if root.page == 0 {
            return Ok(false);
        }
        if rect.dims() != self.tree_dims() {
            return Ok(false);
        }
        let target = Entry {
            rect: rect.clone(),
            data: *payload,
        };
        let mut orphans = Vec::new();
        let Some(d) = self.delete_at(root.page, root.height, &target, true, &mut orphans)? else {
            return Ok(false);
        };
        let mut root = match d {
            Deleted::Removed => Root::default(),
            Deleted::Kept(p, _) => Root {
                page: p,
                crc: 0,
                height: root.height,
            },
        };
        root = self.collapse_root(root)?;
        self.meta.rtree = root;
        self.meta.rtree_count -= 1;
        self.reinsert(orphans)?;
        Ok(true)
    }

    /// Replaces branch roots that have a single child by that child.
    fn collapse_root(&mut self, mut root: Root) -> Result<Root> {
        while root.page != 0 && root.height > 0 {
            let node = read_node(self, root.page, root.height, self.tree_dims())?;
            if node.entries.len() != 1 {
                break;
            }
            self.free(root.page);
            root = Root {
                page: node.entries[0].child(),
                crc: 0,
                height: root.height - 1,
            };
        }
        Ok(root)
    }

    /// Reinserts the entries of dissolved nodes at their own level; a branch entry whose level
    /// no longer exists (the tree shrank) is expanded to its leaf entries.
    fn reinsert(&mut self, mut orphans: Vec<(Entry, u32)>) -> Result<()> {
        // Higher levels first, so their subtrees find a tree tall enough to hold them.
        orphans.sort_by_key(|(_, l)| std::cmp::Reverse(*l));
        for (e, level) in orphans {
            let height = self.meta.rtree.height;
            if level == 0 {
                self.insert_entry(e, 0)?;
            } else if self.meta.rtree.page != 0 && level <= height {
                self.insert_entry(e, level)?;
            } else {
                let sub = Root {
                    page: e.child(),
                    crc: 0,
                    height: level - 1,
                };
                let leaves = all_entries(self, sub, self.tree_dims())?;
                self.free_subtree(sub)?;
                for l in leaves {
                    self.insert_entry(l, 0)?;
                }
            }
        }
        Ok(())
    }

    /// Frees every page of a subtree.
    pub(crate) fn free_subtree(&mut self, root: Root) -> Result<()> {
        if root.page == 0 {
            return Ok(());
        }
        let mut stack = vec![(root.page, root.height)];
        while let Some((page, level)) = stack.pop() {
            if level > 0 {
                let node = read_node(self, page, level, self.tree_dims())?;
                stack.extend(node.entries.iter().map(|e| (e.child(), level - 1)));
            }
            self.free(page);
        }
        Ok(())
    }
}
