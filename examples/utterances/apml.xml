<?xml version="1.0" encoding="UTF-8"?>
<!-- APML-style communicative-function elements: <performative type="greet"> is the function
     "performative:greet", <certainty type="uncertain"> is "certainty:uncertain", and so on. -->
<utterance id="apml">
  <theme>
    <performative type="greet" activation="0.9">Hi</performative>, nice to see you.
  </theme>
  <rheme>
    <certainty type="uncertain" activation="0.7">I am not <emphasis>sure</emphasis></certainty>
    the train will come, <pause duration="0.4"/>
    but <deictic type="you" activation="0.8"><emphasis level="strong">you</emphasis></deictic>
    could <performative type="inform" activation="0.6" pwr="0.8">take the <emphasis>bus</emphasis></performative>.
  </rheme>
</utterance>
