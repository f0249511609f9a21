"""How the GX11's Dynamixel XL330-M288-T servos run: one settings object for the real hand (the
registers written at connect) and the simulation (the torque a stalled servo can give).

Current-based position mode (Operating_Mode 5, the GX11 driver's "force-limited position") tracks the
goal position with the motor current capped at Goal_Current (itself capped by Current_Limit), so the
largest torque a joint gives is the torque constant times that current. The torque constant comes from
the XL330-M288-T specification (ROBOTIS e-Manual): stall torque 0.52 N·m at a stall current of 1.47 A
(5.0 V), i.e. 0.354 N·m/A on the stall line. With the GX11 driver's 300 mA goal current that is
0.106 N·m per joint (0.28 N·m at the 800 mA current limit), far below the 0.52 N·m stall torque.
Only numpy-free stdlib here: the sim, the real backend and configs all import it.
"""

from __future__ import annotations

from dataclasses import dataclass

CURRENT_BASED_POSITION = 5  # Operating_Mode value
MAX_GOAL_PWM = 885
MAX_CURRENT_MA = 1750  # register ceiling of Current_Limit on the XL330 (1 unit = 1 mA)
XL330_STALL_TORQUE_NM = 0.52  # at 5.0 V (ROBOTIS e-Manual, XL330-M288-T)
XL330_STALL_CURRENT_A = 1.47  # at 5.0 V (same source)
XL330_TORQUE_CONSTANT_NM_PER_A = XL330_STALL_TORQUE_NM / XL330_STALL_CURRENT_A  # 0.354 N·m/A


@dataclass
class ServoSettings:
    """Registers written at connect on the real hand, and the torque ceiling of the simulated servos."""

    operating_mode: int = CURRENT_BASED_POSITION  # current-based position (the GX11 driver's mode)
    current_limit_ma: int = 800  # Current_Limit, mA (GX11 driver)
    goal_current_ma: int = 300  # Goal_Current, mA: the torque ceiling in operation (GX11 driver)
    goal_pwm: int = 800  # Goal_PWM (max 885; GX11 driver)
    return_delay_time: int = 0  # 2 us status delay instead of the 500 us factory default

    def validate(self) -> None:
        if self.operating_mode != CURRENT_BASED_POSITION:
            raise ValueError(
                f"operating_mode must be {CURRENT_BASED_POSITION} (current-based position), got {self.operating_mode}"
            )
        if not 0 < self.current_limit_ma <= MAX_CURRENT_MA:
            raise ValueError(f"current_limit_ma must be in 1..{MAX_CURRENT_MA} mA, got {self.current_limit_ma}")
        if not 0 < self.goal_current_ma <= self.current_limit_ma:
            raise ValueError(
                f"goal_current_ma must be in 1..current_limit_ma ({self.current_limit_ma}) mA, "
                f"got {self.goal_current_ma}"
            )
        if not 0 < self.goal_pwm <= MAX_GOAL_PWM:
            raise ValueError(f"goal_pwm must be in 1..{MAX_GOAL_PWM}, got {self.goal_pwm}")

    @property
    def torque_limit_nm(self) -> float:
        """Largest joint torque in operation: torque constant x goal current (capped by the limit)."""
        return XL330_TORQUE_CONSTANT_NM_PER_A * min(self.goal_current_ma, self.current_limit_ma) / 1000.0
