//! The sensory signals a network may read and the four sensory sets of the paper (SPEC §5.2–§5.3).

use serde::{Deserialize, Serialize};

/// CSV column of the true joint angle x1 (rad, π = upright), the network's training target (SPEC §5.2).
pub const JOINT_ANGLE_COLUMN: &str = "joint_angle_rad";

/// One sensory signal (SPEC §5.2). Motor 1 drives tendon 1 (the agonist, positive joint torque), motor 2 tendon 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Signal {
    /// x3: motor 1 angle (rad, absolute, with its large offset; SPEC §1.2).
    Motor1Angle,
    /// x4: motor 1 velocity (rad/s, the exact state).
    Motor1Velocity,
    /// d2x3: motor 1 acceleration (rad/s², finite difference of the velocity; SPEC §5.2).
    Motor1Acceleration,
    /// x5: motor 2 angle (rad).
    Motor2Angle,
    /// x6: motor 2 velocity (rad/s).
    Motor2Velocity,
    /// d2x5: motor 2 acceleration (rad/s², finite difference).
    Motor2Acceleration,
    /// fT1: tendon 1 tension (N; SPEC §1.3).
    Tendon1Tension,
    /// dfT1: tendon 1 tension rate (N/s, finite difference).
    Tendon1TensionRate,
    /// d2fT1: tendon 1 tension second derivative (N/s², twice differenced).
    Tendon1TensionAcceleration,
    /// fT2: tendon 2 tension (N).
    Tendon2Tension,
    /// dfT2: tendon 2 tension rate (N/s).
    Tendon2TensionRate,
    /// d2fT2: tendon 2 tension second derivative (N/s²).
    Tendon2TensionAcceleration,
}

impl Signal {
    /// Position of this signal in [`Signal::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Every signal, in the order of the All Available Data set.
    pub const ALL: [Signal; 12] = [
        Signal::Motor1Angle,
        Signal::Motor1Velocity,
        Signal::Motor1Acceleration,
        Signal::Motor2Angle,
        Signal::Motor2Velocity,
        Signal::Motor2Acceleration,
        Signal::Tendon1Tension,
        Signal::Tendon1TensionRate,
        Signal::Tendon1TensionAcceleration,
        Signal::Tendon2Tension,
        Signal::Tendon2TensionRate,
        Signal::Tendon2TensionAcceleration,
    ];

    /// The CSV column name of this signal, unit included (shared by the simulator's export and `evaluate`).
    pub const fn column_name(self) -> &'static str {
        match self {
            Signal::Motor1Angle => "motor1_angle_rad",
            Signal::Motor1Velocity => "motor1_velocity_rad_per_s",
            Signal::Motor1Acceleration => "motor1_acceleration_rad_per_s2",
            Signal::Motor2Angle => "motor2_angle_rad",
            Signal::Motor2Velocity => "motor2_velocity_rad_per_s",
            Signal::Motor2Acceleration => "motor2_acceleration_rad_per_s2",
            Signal::Tendon1Tension => "tendon1_tension_n",
            Signal::Tendon1TensionRate => "tendon1_tension_rate_n_per_s",
            Signal::Tendon1TensionAcceleration => "tendon1_tension_accel_n_per_s2",
            Signal::Tendon2Tension => "tendon2_tension_n",
            Signal::Tendon2TensionRate => "tendon2_tension_rate_n_per_s",
            Signal::Tendon2TensionAcceleration => "tendon2_tension_accel_n_per_s2",
        }
    }

    /// The short name the paper's code uses (`x3`, `dx3`, `d2x3`, `fT1`, …; SPEC §5.2).
    pub const fn paper_name(self) -> &'static str {
        match self {
            Signal::Motor1Angle => "x3",
            Signal::Motor1Velocity => "dx3",
            Signal::Motor1Acceleration => "d2x3",
            Signal::Motor2Angle => "x5",
            Signal::Motor2Velocity => "dx5",
            Signal::Motor2Acceleration => "d2x5",
            Signal::Tendon1Tension => "fT1",
            Signal::Tendon1TensionRate => "dfT1",
            Signal::Tendon1TensionAcceleration => "d2fT1",
            Signal::Tendon2Tension => "fT2",
            Signal::Tendon2TensionRate => "dfT2",
            Signal::Tendon2TensionAcceleration => "d2fT2",
        }
    }

    /// The signal whose [`Signal::column_name`] is `name`, if any.
    pub fn from_column_name(name: &str) -> Option<Signal> {
        Signal::ALL.into_iter().find(|s| s.column_name() == name)
    }
}

/// One of the paper's four sensory sets (SPEC §5.3): which signals a network reads, in which order.
///
/// Its one spelling is [`SensorySet::cli_name`]: `Display`, `FromStr` and serde all use it (serde also reads the
/// variant names, which older run records hold). A weight blob stores [`SensorySet::code`] instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum SensorySet {
    /// "All Available Data" (code group `all`): 12 inputs.
    #[serde(rename = "all", alias = "AllAvailable")]
    AllAvailable,
    /// "Bio-Inspired Set" (code group `bio`): motor angles, velocities and tendon tensions, 6 inputs.
    #[serde(rename = "bio", alias = "BioInspired")]
    BioInspired,
    /// "Motor Position and Velocity Only" (code group `kinapprox`): 4 inputs.
    #[serde(rename = "motor-pos-vel", alias = "MotorPosVel")]
    MotorPosVel,
    /// "All Motor Data" (code group `allmotor`): motor angles, velocities and accelerations, 6 inputs.
    #[serde(rename = "all-motor", alias = "AllMotor")]
    AllMotor,
}

impl core::fmt::Display for SensorySet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.cli_name())
    }
}

/// A name that is no sensory set (from [`SensorySet`]'s `FromStr`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownSensorySet;

impl core::fmt::Display for UnknownSensorySet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("unknown sensory set (all, bio, motor-pos-vel, all-motor)")
    }
}

impl core::error::Error for UnknownSensorySet {}

impl core::str::FromStr for SensorySet {
    type Err = UnknownSensorySet;

    /// [`SensorySet::from_cli_name`].
    fn from_str(name: &str) -> Result<SensorySet, UnknownSensorySet> {
        SensorySet::from_cli_name(name).ok_or(UnknownSensorySet)
    }
}

const ALL_AVAILABLE_SIGNALS: [Signal; 12] = Signal::ALL;
const BIO_INSPIRED_SIGNALS: [Signal; 6] = [
    Signal::Motor1Angle,
    Signal::Motor1Velocity,
    Signal::Motor2Angle,
    Signal::Motor2Velocity,
    Signal::Tendon1Tension,
    Signal::Tendon2Tension,
];
const MOTOR_POS_VEL_SIGNALS: [Signal; 4] = [
    Signal::Motor1Angle,
    Signal::Motor1Velocity,
    Signal::Motor2Angle,
    Signal::Motor2Velocity,
];
const ALL_MOTOR_SIGNALS: [Signal; 6] = [
    Signal::Motor1Angle,
    Signal::Motor1Velocity,
    Signal::Motor1Acceleration,
    Signal::Motor2Angle,
    Signal::Motor2Velocity,
    Signal::Motor2Acceleration,
];

impl SensorySet {
    /// The four sets, in the order the paper trains them (SPEC §6.1).
    pub const ALL: [SensorySet; 4] = [
        SensorySet::AllAvailable,
        SensorySet::BioInspired,
        SensorySet::MotorPosVel,
        SensorySet::AllMotor,
    ];

    /// The most inputs any set has (12, All Available Data).
    pub const MAX_INPUTS: usize = 12;

    /// The signals this set reads, in network-input order (SPEC §5.3).
    pub const fn signals(self) -> &'static [Signal] {
        match self {
            SensorySet::AllAvailable => &ALL_AVAILABLE_SIGNALS,
            SensorySet::BioInspired => &BIO_INSPIRED_SIGNALS,
            SensorySet::MotorPosVel => &MOTOR_POS_VEL_SIGNALS,
            SensorySet::AllMotor => &ALL_MOTOR_SIGNALS,
        }
    }

    /// Number of network inputs R (12, 6, 4, 6).
    pub const fn input_count(self) -> usize {
        self.signals().len()
    }

    /// Whether the set contains tendon-tension information.
    pub const fn has_tension(self) -> bool {
        matches!(self, SensorySet::AllAvailable | SensorySet::BioInspired)
    }

    /// The short name used on the command line and in file names: `all`, `bio`, `motor-pos-vel`, `all-motor`.
    pub const fn cli_name(self) -> &'static str {
        match self {
            SensorySet::AllAvailable => "all",
            SensorySet::BioInspired => "bio",
            SensorySet::MotorPosVel => "motor-pos-vel",
            SensorySet::AllMotor => "all-motor",
        }
    }

    /// The paper's name of the set.
    pub const fn paper_name(self) -> &'static str {
        match self {
            SensorySet::AllAvailable => "All Available Data",
            SensorySet::BioInspired => "Bio-Inspired Set",
            SensorySet::MotorPosVel => "Motor Position and Velocity Only",
            SensorySet::AllMotor => "All Motor Data",
        }
    }

    /// The set whose [`SensorySet::cli_name`] is `name` (the paper code's group names `kinapprox` and `allmotor`
    /// are accepted too).
    pub fn from_cli_name(name: &str) -> Option<SensorySet> {
        match name {
            "kinapprox" => Some(SensorySet::MotorPosVel),
            "allmotor" => Some(SensorySet::AllMotor),
            _ => SensorySet::ALL.into_iter().find(|s| s.cli_name() == name),
        }
    }

    /// The one-byte code of this set in a weight blob (stable; see `BLOB.md`).
    pub const fn code(self) -> u8 {
        match self {
            SensorySet::AllAvailable => 0,
            SensorySet::BioInspired => 1,
            SensorySet::MotorPosVel => 2,
            SensorySet::AllMotor => 3,
        }
    }

    /// The set with blob code `code`, if any.
    pub const fn from_code(code: u8) -> Option<SensorySet> {
        match code {
            0 => Some(SensorySet::AllAvailable),
            1 => Some(SensorySet::BioInspired),
            2 => Some(SensorySet::MotorPosVel),
            3 => Some(SensorySet::AllMotor),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn index_is_the_position_in_all() {
        for (k, signal) in Signal::ALL.into_iter().enumerate() {
            assert_eq!(signal.index(), k);
        }
    }

    use super::*;

    #[test]
    fn input_counts_match_spec_5_3() {
        let counts: Vec<usize> = SensorySet::ALL.iter().map(|s| s.input_count()).collect();
        assert_eq!(counts, vec![12, 6, 4, 6]);
    }

    #[test]
    fn bio_inspired_order_is_angles_velocities_then_tensions() {
        let names: Vec<&str> = SensorySet::BioInspired
            .signals()
            .iter()
            .map(|s| s.paper_name())
            .collect();
        assert_eq!(names, vec!["x3", "dx3", "x5", "dx5", "fT1", "fT2"]);
    }

    #[test]
    fn names_and_codes_round_trip() {
        for set in SensorySet::ALL {
            assert_eq!(SensorySet::from_cli_name(set.cli_name()), Some(set));
            assert_eq!(SensorySet::from_code(set.code()), Some(set));
        }
        assert_eq!(SensorySet::from_code(4), None);
        assert_eq!(
            SensorySet::from_cli_name("kinapprox"),
            Some(SensorySet::MotorPosVel)
        );
        for signal in Signal::ALL {
            assert_eq!(Signal::from_column_name(signal.column_name()), Some(signal));
        }
        assert_eq!(Signal::from_column_name(JOINT_ANGLE_COLUMN), None);
    }

    #[test]
    fn only_tension_sets_report_tension() {
        let with: Vec<bool> = SensorySet::ALL.iter().map(|s| s.has_tension()).collect();
        assert_eq!(with, vec![true, true, false, false]);
    }
}
