//! What the dataset's steps see of a build: the manifest and the object catalog, as the
//! engine's [`Context`].

use langshape_engine::Context;

use crate::DatasetError;
use crate::catalog::Catalog;
use crate::manifest::Manifest;

/// The context of a dataset build.
#[derive(Debug)]
pub struct BuildContext {
    /// The build's manifest.
    pub manifest: Manifest,
    /// The scanned source, objects sorted by id.
    pub catalog: Catalog,
}

impl Context for BuildContext {
    type Error = DatasetError;

    fn object_count(&self) -> usize {
        self.catalog.objects.len()
    }

    fn object_id(&self, index: usize) -> &str {
        &self.catalog.objects[index].object_id
    }

    fn shard_count(&self) -> u32 {
        self.manifest.build.shards
    }
}

/// What a dataset step reads while it runs one shard.
pub type StepInput<'a> = langshape_engine::StepInput<'a, BuildContext>;
