"""The board's entry point: binds the µC program to ``machine.Pin`` and ``machine.UART``.

Copy ``firmware/`` (without ``host.py``, ``bench.py``, ``sim.py`` and ``mpy/``) to the board as a
package and a one-line ``main.py`` at its root: ``import firmware.main; firmware.main.run()``.

``PINS`` is the wiring of the reference build (GPIO numbers of a Raspberry Pi Pico W; change it
to your board); the UART runs at 115200 8N1 to the Bluetooth SPP or USB-serial bridge of the PC
link. This is the only module that imports ``machine``.
"""

PINS = {
    "step_x": 2,
    "dir_x": 3,
    "step_y": 4,
    "dir_y": 5,
    "step_r": 6,
    "dir_r": 7,
    "striker": 8,
    "error_led": 25,
    "move": 10,
    "shot": 11,
    "cancel": (12, 13, 14),  # the cancel button, then the stop buttons
    "home_x": 15,
    "home_y": 16,
    "home_r": 17,
}
UART_ID = 0
BAUDRATE = 115200
# Receive buffer: during motion the UART is read every 10 ms (comm_period), 115 bytes at most.
UART_RX_BUFFER = 512


def board_pins(machine, numbers=None) -> dict:
    """The pin objects of the machine wiring (``numbers``: GPIO numbers like ``PINS``)."""
    numbers = PINS if numbers is None else numbers
    pin = machine.Pin
    out = {}
    for name in ("step_x", "dir_x", "step_y", "dir_y", "step_r", "dir_r", "striker", "error_led"):
        out[name] = pin(numbers[name], pin.OUT, value=0)
    for name in ("move", "shot"):
        out[name] = pin(numbers[name], pin.IN, pin.PULL_UP)
    out["cancel"] = [pin(n, pin.IN, pin.PULL_UP) for n in numbers["cancel"]]
    for name in ("home_x", "home_y", "home_r"):
        out[name] = pin(numbers[name], pin.IN)
    return out


def build(machine=None, config=None, emit=None):
    """The controller on this board (``machine``: the module, for tests a stand-in)."""
    if machine is None:
        import machine
    from firmware.config import make_config
    from firmware.hal import TicksClock, no_events
    from firmware.wiring import build_controller

    uart = machine.UART(
        UART_ID, baudrate=BAUDRATE, bits=8, parity=None, stop=1, rxbuf=UART_RX_BUFFER
    )
    return build_controller(
        config or make_config(),
        TicksClock(),
        uart,
        board_pins(machine),
        emit or no_events,
    )


def run() -> None:
    """Power-on: home, then serve buttons and the PC link forever."""
    controller = build()
    controller.start()
    controller.run_forever()
