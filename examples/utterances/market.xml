<?xml version="1.0" encoding="UTF-8"?>
<!-- paper-study1 (examples/designs/paper-study1.toml; docs/design-format.md, "paper-study1"):
     five tags of graded activation, one in each interval the oac levels of an utterance base cut
     (0.4, 0.55, 0.7, 0.85, 1.0 keep tags above 0.6, 0.45, 0.3, 0.15, 0: 1, 2, 3, 4, 5 tags), so
     every oac pair changes how many are gestured. Two-handed lexemes sit in the 0.4 and 0.25 slots
     (the tags the half-size oac pairs remove and add), where a one-handed gesture changed too
     little on screen. Accents (<emphasis>) are placed for rep: early in
     the 0.9 gesture's clause (a stroke rep -0.5 keeps, rep -1 not), soon after the 0.4 anchor (rep
     0 keeps it, rep -0.5 not), and the short 0.55 clause is followed by a long one whose accents
     only a rep +1 horizon reaches ("How the utterances are built" there). -->
<utterance id="market">
  <theme>
    A <function name="size:big" activation="0.9"><emphasis>huge</emphasis></function>
    and warm <emphasis>welcome</emphasis> to the <emphasis>market</emphasis>!
  </theme>
  <rheme>
    We sell <function name="shape:round" activation="0.25"><emphasis>round</emphasis></function> cheeses,
    <emphasis>fresh</emphasis> bread, and <emphasis>fish</emphasis>,
  </rheme>
  <rheme>
    at <function name="size:small" activation="0.55"><emphasis>tiny</emphasis></function> prices,
  </rheme>
  <theme>
    and <function name="deictic:there" activation="0.1">over <emphasis>there</emphasis></function>,
    by the <emphasis>river</emphasis>, the <emphasis>flowers</emphasis>,
  </theme>
  <rheme>
    or else <function name="certainty:uncertain" activation="0.4"><emphasis>maybe</emphasis></function>
    a <emphasis>bit</emphasis> <emphasis>further</emphasis>.
  </rheme>
</utterance>
