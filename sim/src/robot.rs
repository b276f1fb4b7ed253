//! The SmartROB-2 differential drive: wheel commands and the speed and acceleration limits that
//! turn a command into actual wheel speeds. Entry points: [`WheelCommand`], [`Drive`].

use crate::config::RobotConfig;

/// Wheel rim speeds, m/s (positive forward). A command or an actual state of the drive.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelCommand {
    /// Left wheel rim speed, m/s.
    pub left: f64,
    /// Right wheel rim speed, m/s.
    pub right: f64,
}

impl WheelCommand {
    /// Both wheels at rest.
    pub const STOP: WheelCommand = WheelCommand { left: 0.0, right: 0.0 };

    /// The wheel speeds for forward speed `v` (m/s) and turn rate `omega` (rad/s,
    /// counter-clockwise) of a robot whose wheels are `wheel_separation` metres apart.
    #[must_use]
    pub fn from_twist(v: f64, omega: f64, wheel_separation: f64) -> Self {
        let half = 0.5 * omega * wheel_separation;
        WheelCommand { left: v - half, right: v + half }
    }

    /// Forward speed (m/s) and turn rate (rad/s) of these wheel speeds.
    #[must_use]
    pub fn to_twist(self, wheel_separation: f64) -> (f64, f64) {
        (0.5 * (self.left + self.right), (self.right - self.left) / wheel_separation)
    }

    /// The command with NaN replaced by 0 and both speeds scaled down together (keeping the
    /// path's curvature) so that neither exceeds `max_speed`.
    #[must_use]
    pub fn limited(self, max_speed: f64) -> Self {
        let clean = |v: f64| if v.is_finite() { v } else { v.signum() * max_speed * 2.0 };
        let (mut l, mut r) = (self.left, self.right);
        if l.is_nan() {
            l = 0.0;
        }
        if r.is_nan() {
            r = 0.0;
        }
        let (l, r) = (clean(l), clean(r));
        let top = l.abs().max(r.abs());
        if top > max_speed {
            let k = max_speed / top;
            WheelCommand { left: l * k, right: r * k }
        } else {
            WheelCommand { left: l, right: r }
        }
    }
}

/// The drive's actual wheel speeds, following the command within the acceleration limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    cfg: RobotConfig,
    target: WheelCommand,
    actual: WheelCommand,
}

impl Drive {
    /// A drive at rest.
    #[must_use]
    pub fn new(cfg: RobotConfig) -> Self {
        Drive { cfg, target: WheelCommand::STOP, actual: WheelCommand::STOP }
    }

    /// Sets the command; it is limited to the speed limit at once.
    pub fn set_command(&mut self, cmd: WheelCommand) {
        self.target = cmd.limited(self.cfg.max_wheel_speed);
    }

    /// The (speed-limited) command.
    #[must_use]
    pub fn command(&self) -> WheelCommand {
        self.target
    }

    /// The actual wheel speeds.
    #[must_use]
    pub fn actual(&self) -> WheelCommand {
        self.actual
    }

    /// Moves the actual speeds toward the command by at most `max_wheel_accel·dt` each and
    /// returns the speeds held over the next `dt`.
    pub fn advance(&mut self, dt: f64) -> WheelCommand {
        let dv = self.cfg.max_wheel_accel * dt;
        let toward = |cur: f64, goal: f64| cur + (goal - cur).clamp(-dv, dv);
        self.actual = WheelCommand {
            left: toward(self.actual.left, self.target.left),
            right: toward(self.actual.right, self.target.right),
        };
        self.actual
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twist_round_trips() {
        let c = WheelCommand::from_twist(0.3, 0.8, 0.5);
        assert!((c.left - 0.1).abs() < 1e-12 && (c.right - 0.5).abs() < 1e-12);
        let (v, w) = c.to_twist(0.5);
        assert!((v - 0.3).abs() < 1e-12 && (w - 0.8).abs() < 1e-12);
    }

    #[test]
    fn limits_keep_curvature_and_reject_nan() {
        let c = WheelCommand { left: 1.2, right: 0.6 }.limited(0.6);
        assert!((c.left - 0.6).abs() < 1e-12 && (c.right - 0.3).abs() < 1e-12);
        let c = WheelCommand { left: f64::NAN, right: f64::INFINITY }.limited(0.6);
        assert_eq!(c, WheelCommand { left: 0.0, right: 0.6 });
    }

    #[test]
    fn acceleration_is_limited() {
        let mut d = Drive::new(RobotConfig::default());
        d.set_command(WheelCommand { left: 0.6, right: -0.6 });
        let a = d.advance(0.1);
        assert!((a.left - 0.1).abs() < 1e-12 && (a.right + 0.1).abs() < 1e-12);
        for _ in 0..10 {
            d.advance(0.1);
        }
        assert_eq!(d.actual(), d.command());
    }
}
