"""The µC program (MicroPython-compatible), its byte protocol and a simulated machine.

Modules (seed §3.2.1 sensor-controller-actuator; all but ``host`` and ``bench`` run unchanged on
MicroPython 1.27):

- ``protocol``: the byte protocol codec both ends use: the seed's v1 and the framed v2
  (``encode_shot``, ``encode_frame``, ``Parser``, constants).
- ``link``: one end of the link above the codec, on both ends: v1/v2 negotiation, sequence
  numbers, resent frames; ``PcLink``, the PC's end, adds the request rate limit, bounded
  receipts and the noisy-link warning.
- ``config``: every machine number (ranges, park positions, steps, speeds, timeouts, pulses).
- ``controller``: the state machine and main loop; ``sensors``: buttons and home sensors →
  flags; ``communicator``: request and receipt with timeout and retries; ``interpreter``: shot
  validation, motion plan, strike; ``motion``: trapezoidal straight-line moves step by step;
  ``signals``: stepper, striker and lamp pins; ``state``: the position; ``hal``: the hardware
  interfaces and the board clock; ``wiring``: all of it assembled from pins; ``main``: the
  board binding (``machine``).
- ``sim``: the simulated machine, fake clock and fake link; ``host``: the firmware on the
  simulated machine over a real serial port (pyserial), and joined pseudo-terminals;
  ``bench``: ``poolbot bench firmware``.
- ``mpy/``: the same checks run on real MicroPython in Node.js (``make deps-node``).

The package imports nothing itself, so that a board loads only the modules it uses.
"""
