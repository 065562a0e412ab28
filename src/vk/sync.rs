//! Synchronisation state and the barriers derived from it (synchronization2).
//!
//! Passes never place barriers by hand. Each resource remembers how it was last used; a pass
//! declares how it is about to use it (an [`Access`]) and [`Tracker`] works out the barrier:
//! - a write, or any change of image layout, waits for the last write and every read since;
//! - a read waits for the last write, once per reading stage and access.

use ash::vk;

/// One way a pass uses a resource: pipeline stage, access mask and (for images) layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Access {
    pub stage: vk::PipelineStageFlags2,
    pub access: vk::AccessFlags2,
    pub layout: vk::ImageLayout,
}

const WRITE_BITS: vk::AccessFlags2 = vk::AccessFlags2::from_raw(
    vk::AccessFlags2::SHADER_WRITE.as_raw()
        | vk::AccessFlags2::SHADER_STORAGE_WRITE.as_raw()
        | vk::AccessFlags2::COLOR_ATTACHMENT_WRITE.as_raw()
        | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE.as_raw()
        | vk::AccessFlags2::TRANSFER_WRITE.as_raw()
        | vk::AccessFlags2::HOST_WRITE.as_raw()
        | vk::AccessFlags2::MEMORY_WRITE.as_raw(),
);

impl Access {
    /// Never used (a fresh resource); its contents are undefined.
    pub const NONE: Access = Access::new(
        vk::PipelineStageFlags2::NONE,
        vk::AccessFlags2::NONE,
        vk::ImageLayout::UNDEFINED,
    );
    pub const COMPUTE_STORAGE_READ: Access = Access::new(
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_STORAGE_READ,
        vk::ImageLayout::GENERAL,
    );
    pub const COMPUTE_STORAGE_WRITE: Access = Access::new(
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_STORAGE_WRITE,
        vk::ImageLayout::GENERAL,
    );
    pub const COMPUTE_STORAGE_READ_WRITE: Access = Access::new(
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::from_raw(
            vk::AccessFlags2::SHADER_STORAGE_READ.as_raw() | vk::AccessFlags2::SHADER_STORAGE_WRITE.as_raw(),
        ),
        vk::ImageLayout::GENERAL,
    );
    pub const COMPUTE_SAMPLED_READ: Access = Access::new(
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_SAMPLED_READ,
        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    );
    pub const COMPUTE_UNIFORM_READ: Access = Access::new(
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::UNIFORM_READ,
        vk::ImageLayout::UNDEFINED,
    );
    pub const FRAGMENT_SAMPLED_READ: Access = Access::new(
        vk::PipelineStageFlags2::FRAGMENT_SHADER,
        vk::AccessFlags2::SHADER_SAMPLED_READ,
        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    );
    pub const COLOR_ATTACHMENT_WRITE: Access = Access::new(
        vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
        vk::AccessFlags2::from_raw(
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE.as_raw()
                | vk::AccessFlags2::COLOR_ATTACHMENT_READ.as_raw(),
        ),
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
    );
    pub const DEPTH_ATTACHMENT_WRITE: Access = Access::new(
        vk::PipelineStageFlags2::from_raw(
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS.as_raw()
                | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS.as_raw(),
        ),
        vk::AccessFlags2::from_raw(
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE.as_raw()
                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ.as_raw(),
        ),
        vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
    );
    pub const TRANSFER_READ: Access = Access::new(
        vk::PipelineStageFlags2::COPY,
        vk::AccessFlags2::TRANSFER_READ,
        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
    );
    pub const TRANSFER_WRITE: Access = Access::new(
        vk::PipelineStageFlags2::from_raw(
            vk::PipelineStageFlags2::COPY.as_raw() | vk::PipelineStageFlags2::CLEAR.as_raw(),
        ),
        vk::AccessFlags2::TRANSFER_WRITE,
        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
    );
    pub const HOST_READ: Access = Access::new(
        vk::PipelineStageFlags2::HOST,
        vk::AccessFlags2::HOST_READ,
        vk::ImageLayout::UNDEFINED,
    );
    pub const VERTEX_INPUT_READ: Access = Access::new(
        vk::PipelineStageFlags2::VERTEX_INPUT,
        vk::AccessFlags2::from_raw(
            vk::AccessFlags2::VERTEX_ATTRIBUTE_READ.as_raw() | vk::AccessFlags2::INDEX_READ.as_raw(),
        ),
        vk::ImageLayout::UNDEFINED,
    );
    pub const INDIRECT_READ: Access = Access::new(
        vk::PipelineStageFlags2::DRAW_INDIRECT,
        vk::AccessFlags2::INDIRECT_COMMAND_READ,
        vk::ImageLayout::UNDEFINED,
    );

    pub const fn new(
        stage: vk::PipelineStageFlags2,
        access: vk::AccessFlags2,
        layout: vk::ImageLayout,
    ) -> Self {
        Self {
            stage,
            access,
            layout,
        }
    }

    pub fn writes(&self) -> bool {
        self.access.intersects(WRITE_BITS)
    }
}

/// What the tracker knows of one resource.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct State {
    pub last_write: Access,
    /// Stages and accesses that have read since the last write (and waited for it).
    pub read_stages: vk::PipelineStageFlags2,
    pub read_access: vk::AccessFlags2,
    pub layout: vk::ImageLayout,
}

impl State {
    pub const FRESH: State = State {
        last_write: Access::NONE,
        read_stages: vk::PipelineStageFlags2::NONE,
        read_access: vk::AccessFlags2::NONE,
        layout: vk::ImageLayout::UNDEFINED,
    };
}

/// A barrier to place before `next`, as (src stage, src access, dst stage, dst access, old
/// layout, new layout); `None` when `next` needs no wait.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Transition {
    pub src_stage: vk::PipelineStageFlags2,
    pub src_access: vk::AccessFlags2,
    pub dst_stage: vk::PipelineStageFlags2,
    pub dst_access: vk::AccessFlags2,
    pub old_layout: vk::ImageLayout,
    pub new_layout: vk::ImageLayout,
}

/// Works out the barrier for `next` and updates `state`. `is_image` decides whether layouts
/// matter.
pub(crate) fn transition(state: &mut State, next: Access, is_image: bool) -> Option<Transition> {
    let layout_change = is_image && state.layout != next.layout;
    if next.writes() || layout_change {
        let t = Transition {
            src_stage: state.last_write.stage | state.read_stages,
            src_access: state.last_write.access & WRITE_BITS,
            dst_stage: next.stage,
            dst_access: next.access,
            old_layout: state.layout,
            new_layout: if is_image {
                next.layout
            } else {
                vk::ImageLayout::UNDEFINED
            },
        };
        *state = State {
            last_write: if next.writes() {
                next
            } else {
                Access {
                    access: vk::AccessFlags2::NONE,
                    ..next
                }
            },
            read_stages: if next.writes() {
                vk::PipelineStageFlags2::NONE
            } else {
                next.stage
            },
            read_access: if next.writes() {
                vk::AccessFlags2::NONE
            } else {
                next.access
            },
            layout: if is_image {
                next.layout
            } else {
                vk::ImageLayout::UNDEFINED
            },
        };
        return Some(t);
    }
    // A read in the current layout: wait for the last write once per stage and access.
    let already = state.read_stages.contains(next.stage) && state.read_access.contains(next.access);
    if already || state.last_write.stage == vk::PipelineStageFlags2::NONE {
        state.read_stages |= next.stage;
        state.read_access |= next.access;
        return None;
    }
    state.read_stages |= next.stage;
    state.read_access |= next.access;
    Some(Transition {
        src_stage: state.last_write.stage,
        src_access: state.last_write.access & WRITE_BITS,
        dst_stage: next.stage,
        dst_access: next.access,
        old_layout: state.layout,
        new_layout: state.layout,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_after_write_waits_once_per_stage() {
        let mut s = State::FRESH;
        assert!(
            transition(&mut s, Access::COMPUTE_STORAGE_WRITE, true).is_some(),
            "layout change from UNDEFINED"
        );
        let t = transition(&mut s, Access::COMPUTE_STORAGE_READ, true).expect("RAW needs a barrier");
        assert_eq!(t.src_access, vk::AccessFlags2::SHADER_STORAGE_WRITE);
        assert!(
            transition(&mut s, Access::COMPUTE_STORAGE_READ, true).is_none(),
            "second read of the same stage"
        );
    }

    #[test]
    fn write_after_read_waits_for_the_readers() {
        let mut s = State::FRESH;
        transition(&mut s, Access::COMPUTE_STORAGE_WRITE, true);
        transition(&mut s, Access::COMPUTE_STORAGE_READ, true);
        let t = transition(&mut s, Access::COMPUTE_STORAGE_WRITE, true).expect("WAR needs a barrier");
        assert!(t.src_stage.contains(vk::PipelineStageFlags2::COMPUTE_SHADER));
    }

    #[test]
    fn layout_change_is_a_barrier_even_for_reads() {
        let mut s = State::FRESH;
        transition(&mut s, Access::COMPUTE_STORAGE_WRITE, true);
        let t = transition(&mut s, Access::TRANSFER_READ, true).expect("GENERAL -> TRANSFER_SRC");
        assert_eq!(t.new_layout, vk::ImageLayout::TRANSFER_SRC_OPTIMAL);
        assert_eq!(t.src_access, vk::AccessFlags2::SHADER_STORAGE_WRITE);
    }
}
