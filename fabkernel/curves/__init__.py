"""Layer 2: curves -- exact B-spline design curves (tolerance + minimum bend radius), rotary-draw
line-arc centrelines with bend tables, roll-bent biarc chains, clearance between curves."""
