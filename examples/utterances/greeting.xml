<?xml version="1.0" encoding="UTF-8"?>
<!-- A short greeting: a wave on the theme, a size gesture and a beat in the rheme. -->
<utterance id="greeting">
  <theme>
    <function name="greeting" activation="0.9"><emphasis>Hello</emphasis></function> there, my friend.
  </theme>
  <rheme>
    Yesterday I caught a <function name="size:big" activation="0.8"><emphasis>huge</emphasis> fish</function>,
    and it was <emphasis activation="0.5">really</emphasis> heavy.
  </rheme>
</utterance>
