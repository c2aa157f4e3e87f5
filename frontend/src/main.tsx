import { render } from "preact";
import "uplot/dist/uPlot.min.css";
import "./styles.css";
import { App } from "./app";
import { Session } from "./session";

const session = new Session();
render(<App session={session} />, document.getElementById("app")!);
