"""How driven coordinates move and what loads act over time: analytic laws θ(t), θ̇(t),
θ̈(t) (:mod:`.laws`), recorded tables made functions of time (:mod:`.processing`), a table
column as a law (:mod:`.table`) and loads recorded over time (:mod:`.loads`)."""
