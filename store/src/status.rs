//! The typed states of a model and of a training job, stored as their lowercase names.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Where a model is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelStatus {
    /// Its jobs wait for a worker.
    Queued,
    /// A worker fits at least one of its outputs.
    Training,
    /// Every output is fitted: it predicts.
    Ready,
    /// A fit failed; `error` says why.
    Failed,
    /// Cancelled before it was ready.
    Cancelled,
}

impl ModelStatus {
    /// Every status, in life order.
    pub const ALL: [ModelStatus; 5] = [
        ModelStatus::Queued,
        ModelStatus::Training,
        ModelStatus::Ready,
        ModelStatus::Failed,
        ModelStatus::Cancelled,
    ];

    /// The stored and shown name.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelStatus::Queued => "queued",
            ModelStatus::Training => "training",
            ModelStatus::Ready => "ready",
            ModelStatus::Failed => "failed",
            ModelStatus::Cancelled => "cancelled",
        }
    }

    /// Queued or training: the model still changes, and counts against its dataset's cap.
    pub fn is_active(self) -> bool {
        matches!(self, ModelStatus::Queued | ModelStatus::Training)
    }

    /// Ready, failed or cancelled: nothing changes any more.
    pub fn is_final(self) -> bool {
        !self.is_active()
    }
}

/// Where a training job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waits for a worker.
    Queued,
    /// Held by a worker under a lease.
    Running,
    /// Its output is fitted and stored.
    Succeeded,
    /// The fit failed, or the job was interrupted too often.
    Failed,
    /// Its model was cancelled or deleted.
    Cancelled,
}

impl JobState {
    /// Every state.
    pub const ALL: [JobState; 5] = [
        JobState::Queued,
        JobState::Running,
        JobState::Succeeded,
        JobState::Failed,
        JobState::Cancelled,
    ];

    /// The stored and shown name.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }
}

/// A stored name that is not one of the enum's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} {name:?}")]
pub struct UnknownName {
    kind: &'static str,
    name: String,
}

macro_rules! stored_as_text {
    ($ty:ident, $kind:literal) => {
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $ty {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                Self::ALL
                    .into_iter()
                    .find(|v| v.as_str() == s)
                    .ok_or_else(|| UnknownName {
                        kind: $kind,
                        name: s.to_owned(),
                    })
            }
        }

        impl<DB: sqlx::Database> sqlx::Type<DB> for $ty
        where
            str: sqlx::Type<DB>,
        {
            fn type_info() -> DB::TypeInfo {
                <str as sqlx::Type<DB>>::type_info()
            }
            fn compatible(ty: &DB::TypeInfo) -> bool {
                <str as sqlx::Type<DB>>::compatible(ty)
            }
        }

        impl<'r, DB: sqlx::Database> sqlx::Decode<'r, DB> for $ty
        where
            &'r str: sqlx::Decode<'r, DB>,
        {
            fn decode(
                value: <DB as sqlx::Database>::ValueRef<'r>,
            ) -> Result<Self, sqlx::error::BoxDynError> {
                Ok(<&str as sqlx::Decode<DB>>::decode(value)?.parse()?)
            }
        }

        impl<'q, DB: sqlx::Database> sqlx::Encode<'q, DB> for $ty
        where
            &'static str: sqlx::Encode<'q, DB>,
        {
            fn encode_by_ref(
                &self,
                buf: &mut <DB as sqlx::Database>::ArgumentBuffer,
            ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
                <&'static str as sqlx::Encode<'q, DB>>::encode(self.as_str(), buf)
            }
        }
    };
}

stored_as_text!(ModelStatus, "model status");
stored_as_text!(JobState, "job state");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_only_queued_and_training_are_active() {
        for s in ModelStatus::ALL {
            assert_eq!(s.as_str().parse::<ModelStatus>(), Ok(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
            assert_eq!(
                s.is_active(),
                matches!(s.as_str(), "queued" | "training"),
                "{s}"
            );
        }
        for s in JobState::ALL {
            assert_eq!(s.as_str().parse::<JobState>(), Ok(s));
        }
        assert!("done".parse::<ModelStatus>().is_err());
    }
}
