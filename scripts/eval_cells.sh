# Reading `touchdown eval`'s markdown table, for the table scripts (sourced, not run):
#   table=$(touchdown eval --gt gt.jsonl det.jsonl); cell 'TP / FP / FN'; median 'rotation error deg'

# The value column of the row named $1.
cell() { grep -F "| $1 |" <<<"$table" | head -1 | awk -F'|' '{print $3}' | xargs; }
# The middle of a "mean / median / …" cell.
median() { cell "$1" | awk -F' / ' '{print $2}'; }
# The board side `sim` renders a family at by default, metres (`detect --side-m`): the leds'
# board is the paper's 46 cm, the balls' 48.4 cm (a 40 cm pattern), every other family's 1 m.
side_of() { case "$1" in leds) echo 0.46 ;; balls) echo 0.48421 ;; dots) echo 0.21 ;; *) echo 1 ;; esac; }
